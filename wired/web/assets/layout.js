// The page's layout: where each machine, group and wire goes, computed by ELK (elkjs, vendored
// as elk.bundled.js) with its layered algorithm: providers to the left of their consumers,
// wires routed orthogonally between the boxes, never through one.
//
// The cell is cut into blocks (what wires or a group join); each block is laid out on its
// own and the blocks are packed in rows, so 25 independent cells make a grid, not a column
// 25 cells tall. A block's layout is kept by its shape (sizes, ports, wires, names left
// out): the identical cells of a line are laid out once.
//
// ELK runs in a Web Worker (layout-worker.js); every distinct shape is sent at once. A shape
// is looked up first in the browser (localStorage), then on the daemon (/api/layouts: what
// another browser's page computed and posted, see wired/web/layouts.py); ELK is started only
// for the shapes neither keeps, and each layout it computes is posted to the daemon. ELK
// costs about a second of CPU to compile and warm up, whatever the size of the cell.
//
// Hints: a group (the spec's `group`) is laid out as one box; a required capability named
// after a compass side says where its provider stands (EAST_*: to the right, the line
// flowing on; WEST_*: to the left; NORTH_*/SOUTH_*: above or below, as the lab cell's
// turntables name their neighbours: a station, see stationsOf); a position (the spec's
// `position`) puts its block on the plan of the line (see pack).
"use strict";
(function () {
  const ELK_VERSION = "0.13.0";
  const STORE = `wired.layouts.elk-${ELK_VERSION}`;
  const KEEP = 256;
  const stored = restore();
  const shapes = new Map();
  const BLOCK_GAP = 48;
  const OPTIONS = {
    "elk.algorithm": "layered",
    "elk.direction": "RIGHT",
    "elk.edgeRouting": "ORTHOGONAL",
    "elk.hierarchyHandling": "INCLUDE_CHILDREN",
    "elk.layered.spacing.nodeNodeBetweenLayers": "56",
    "elk.layered.spacing.edgeNodeBetweenLayers": "14",
    "elk.spacing.nodeNode": "26",
    "elk.spacing.edgeNode": "14",
    "elk.spacing.edgeEdge": "7",
    "elk.layered.considerModelOrder.strategy": "NODES_AND_EDGES",
    "elk.json.edgeCoords": "ROOT",
    "elk.json.shapeCoords": "ROOT",
    "elk.padding": "[top=10,left=10,bottom=10,right=10]",
  };
  const GROUP_PADDING = "[top=34,left=14,bottom=14,right=14]";

  // ELK in its worker: started at the first shape neither the browser nor the daemon keeps
  // (not with the page: on a loaded two-core machine its compiling would slow the drawing of
  // a layout the daemon kept).
  let worker = null;
  const waiting = new Map();
  let asked = 0;
  let compiled = null;
  function start() {
    worker = new Worker("/assets/layout-worker.js");
    worker.onmessage = (ev) => {
      const { id, data, error } = ev.data;
      const answer = waiting.get(id);
      if (!answer) return;
      waiting.delete(id);
      if (error) answer.reject(new Error(`ELK: ${error.message || error}`));
      else answer.resolve(data);
    };
    worker.onerror = (ev) => {
      for (const answer of waiting.values()) answer.reject(new Error(`ELK's worker: ${ev.message}`));
      waiting.clear();
    };
    // When ELK has compiled (its first answer), for the benchmark's account of a load.
    compiled = ask({ cmd: "algorithms" }).then(() => Math.round(performance.now()));
  }
  function ask(message) {
    if (!worker) start();
    return new Promise((resolve, reject) => {
      const id = asked++;
      waiting.set(id, { resolve, reject });
      worker.postMessage({ id, ...message });
    });
  }
  const elkLayout = (graph) => ask({ cmd: "layout", graph });
  const ready = () => compiled;

  // Where a required capability's provider stands, from its name: 1 after it (to the right),
  // -1 before (left, the default: providers feed consumers), with an order hint above/below.
  function compass(capability) {
    const side = /^(NORTH|SOUTH|EAST|WEST)[_-]/i.exec(capability || "");
    return side ? side[1].toUpperCase() : "";
  }

  function find(parent, x) {
    while (parent.get(x) !== x) { parent.set(x, parent.get(parent.get(x))); x = parent.get(x); }
    return x;
  }

  // model: {units: [{id, w, h, group (expanded group or null), order}],
  //         edges: [{id, from: {unit, y}, to: {unit, y}}]}  (from: the provider's end)
  // -> {width, height, units: {id: {x, y, w, h}}, groups: {id: {x, y, w, h}}, edges: {id: [[x, y]...]}}
  async function compute(model) {
    const parent = new Map(model.units.map((u) => [u.id, u.id]));
    const firstOfGroup = new Map();
    for (const u of model.units) {
      if (!u.group) continue;
      if (firstOfGroup.has(u.group)) parent.set(find(parent, u.id), find(parent, firstOfGroup.get(u.group)));
      else firstOfGroup.set(u.group, u.id);
    }
    for (const e of model.edges) parent.set(find(parent, e.from.unit), find(parent, e.to.unit));
    const blocks = new Map();
    for (const u of model.units) {
      const root = find(parent, u.id);
      if (!blocks.has(root)) blocks.set(root, { units: [], edges: [] });
      blocks.get(root).units.push(u);
    }
    for (const e of model.edges) blocks.get(find(parent, e.from.unit)).edges.push(e);
    const prepared = [...blocks.values()].map(prepare);
    await askDaemon(prepared.map((p) => p.shape));
    const laid = await Promise.all(prepared.map((p) => layoutOf(p.graph, p.shape).then(p.finish)));
    // A block stands where the first of its units with a position hint says.
    [...blocks.values()].forEach((b, i) => { laid[i].position = (b.units.find((u) => u.position) || {}).position || null; });
    return pack(laid);
  }

  // A station: a consumer with the providers its NORTH_* and SOUTH_* capabilities name drawn
  // above and below it (a turntable and its plotters), when such a provider has no other
  // wire and is in the consumer's group. ELK lays the station out as one box; the station's
  // own wires are routed here, in lanes beside the consumer (left) and its neighbours (right).
  const STATION_GAP = 26, STATION_MARGIN = 16;
  function stationsOf(block) {
    const degree = new Map();
    for (const e of block.edges) for (const end of [e.from.unit, e.to.unit]) degree.set(end, (degree.get(end) || 0) + 1);
    const byId = new Map(block.units.map((u) => [u.id, u]));
    const stations = new Map(), absorbed = new Map(), inner = new Set();
    for (const e of block.edges) {
      if (e.hint !== "NORTH" && e.hint !== "SOUTH") continue;
      const provider = byId.get(e.from.unit), consumer = byId.get(e.to.unit);
      if (!provider || !consumer || provider === consumer || degree.get(provider.id) !== 1) continue;
      if (e.from.y === null || e.to.y === null || provider.group !== consumer.group) continue;
      if (absorbed.has(consumer.id) || stations.has(provider.id)) continue;
      if (!stations.has(consumer.id)) stations.set(consumer.id, { consumer, NORTH: null, SOUTH: null });
      const station = stations.get(consumer.id);
      if (station[e.hint]) continue;
      station[e.hint] = { unit: provider, edge: e };
      absorbed.set(provider.id, consumer.id);
      inner.add(e);
    }
    for (const st of stations.values()) {
      const above = st.NORTH ? st.NORTH.unit.h + STATION_GAP : 0;
      const below = st.SOUTH ? STATION_GAP + st.SOUTH.unit.h : 0;
      const widest = Math.max(st.consumer.w, ...[st.NORTH, st.SOUTH].filter(Boolean).map((x) => x.unit.w));
      Object.assign(st, { top: above, w: 2 * STATION_MARGIN + widest, h: above + st.consumer.h + below, widest });
    }
    return { stations, absorbed, inner };
  }

  // The boxes of a station laid out at (sx, sy), and its own wires' points.
  function unfold(st, sx, sy, out) {
    const x = sx + STATION_MARGIN, c = st.consumer;
    const cy = sy + st.top;
    out.units[c.id] = { x, y: cy, w: c.w, h: c.h };
    const right = x + st.widest + 8;
    for (const side of ["NORTH", "SOUTH"]) {
      const part = st[side];
      if (!part) continue;
      const p = part.unit, e = part.edge;
      const py = side === "NORTH" ? sy : cy + c.h + STATION_GAP;
      out.units[p.id] = { x, y: py, w: p.w, h: p.h };
      const gap = side === "NORTH" ? sy + p.h + STATION_GAP / 2 : cy + c.h + STATION_GAP / 2;
      const left = sx + (side === "NORTH" ? 5 : 11);
      out.edges[e.id] = [[x + p.w, py + e.from.y], [right, py + e.from.y], [right, gap], [left, gap], [left, cy + e.to.y], [x, cy + e.to.y]];
    }
  }

  // The layout of one shape: kept by this page, by the browser, or computed by ELK (then
  // kept by the browser and posted to the daemon).
  function layoutOf(graph, shape) {
    if (!shapes.has(shape)) {
      const known = stored.get(shape);
      const asking = known ? Promise.resolve(known) : elkLayout(graph).then((result) => post(shape, keep(shape, compact(result))));
      asking.catch(() => shapes.delete(shape));  // a failure is not kept: the next layout asks again
      shapes.set(shape, asking);
    }
    return shapes.get(shape);
  }

  // The daemon's name of a shape (wired/web/layouts.py's shape_key): FNV-1a, 32 bits, of
  // its UTF-8. Only an index: a layout is taken for the very shape it was kept for.
  function shapeKey(shape) {
    let h = 0x811c9dc5;
    for (const byte of new TextEncoder().encode(shape)) h = Math.imul(h ^ byte, 0x01000193) >>> 0;
    return h.toString(16).padStart(8, "0");
  }
  const LAYOUT_KEYS = 64;  // per GET, as wired/web/routes.py reads at most
  const POST_LIMIT = 60 * 1024;  // the daemon takes bodies of 64 KiB at most

  // The shapes neither this page nor the browser knows, asked of the daemon in one GET (per
  // LAYOUT_KEYS); those it keeps are then kept by the browser too. An old daemon, or none
  // kept: ELK lays them out.
  async function askDaemon(wanted) {
    const missing = new Map();
    for (const shape of wanted) if (!shapes.has(shape) && !stored.has(shape)) missing.set(shapeKey(shape), shape);
    const keys = [...missing.keys()];
    for (let i = 0; i < keys.length; i += LAYOUT_KEYS) {
      try {
        const reply = await fetch(`/api/layouts?keys=${keys.slice(i, i + LAYOUT_KEYS).join(",")}`);
        if (!reply.ok) return;
        const found = (await reply.json()).layouts || {};
        for (const [key, entry] of Object.entries(found)) {
          const shape = missing.get(key);
          if (shape === undefined || entry.shape !== shape || shapes.has(shape)) continue;
          shapes.set(shape, Promise.resolve(keep(shape, entry.layout)));
        }
      } catch (_) {
        return;  // the daemon unreachable: ELK lays the cell out
      }
    }
  }

  // A layout ELK computed, given to the daemon for the next browser (it checks that the
  // layout draws its graph); not waited for.
  let posting = 0;  // posts not yet answered (for the tests and the benchmark)
  function post(shape, laid) {
    const body = JSON.stringify({ shape, layout: laid });
    if (body.length <= POST_LIMIT) {
      posting += 1;
      fetch("/api/layouts", { method: "POST", headers: { "Content-Type": "application/json" }, body })
        .catch(() => {}).then(() => { posting -= 1; });
    }
    return laid;
  }

  // One block: ELK's graph with local names (n0, n1, ... in the block's order), so that
  // blocks of the same shape share a layout; `finish` places ELK's answer for it.
  function prepare(block) {
    const { stations, absorbed, inner } = stationsOf(block);
    const units = orderUnits(block).filter((u) => !absorbed.has(u.id));
    const local = new Map(units.map((u, i) => [u.id, `n${i}`]));
    const groups = [...new Set(units.map((u) => u.group).filter(Boolean))];
    const groupName = new Map(groups.map((g, i) => [g, `g${i}`]));
    const size = (u) => (stations.has(u.id) ? stations.get(u.id) : u);
    const nodes = new Map(units.map((u) => [u.id, { id: local.get(u.id), width: size(u).w, height: size(u).h, ports: [], layoutOptions: { "elk.portConstraints": "FIXED_POS" } }]));
    const ports = new Set();
    function port(end, side) {
      const node = nodes.get(end.unit);
      if (end.y === null || end.y === undefined) return node.id;
      const y = end.y + (stations.has(end.unit) ? stations.get(end.unit).top : 0);
      const id = `${node.id}:${side}:${y}`;
      if (!ports.has(id)) {
        ports.add(id);
        node.ports.push({ id, x: side === "E" ? node.width : 0, y, width: 0, height: 0, layoutOptions: { "elk.port.side": side === "E" ? "EAST" : "WEST" } });
      }
      return id;
    }
    const ends = new Map();  // ELK's edge id -> [its left unit, its right unit]
    const edges = [];
    block.edges.forEach((e, i) => {
      if (inner.has(e)) return;
      // ELK's sources go left of its targets: the provider, unless the name says east.
      const [left, right] = e.reverse ? [e.to, e.from] : [e.from, e.to];
      ends.set(`e${i}`, [left.unit, right.unit]);
      edges.push({ id: `e${i}`, sources: [port(left, "E")], targets: [port(right, "W")] });
    });
    const children = [];
    const groupNodes = new Map(groups.map((g) => [g, { id: groupName.get(g), children: [], layoutOptions: { "elk.padding": GROUP_PADDING } }]));
    const placed = new Set();
    for (const u of units) {
      const node = nodes.get(u.id);
      node.ports.sort((a, b) => (a.id < b.id ? -1 : 1));
      if (u.group) {
        const g = groupNodes.get(u.group);
        g.children.push(node);
        if (!placed.has(u.group)) { placed.add(u.group); children.push(g); }
      } else children.push(node);
    }
    const graph = { id: "root", layoutOptions: OPTIONS, children, edges };
    return { graph, shape: JSON.stringify(graph), finish: place };
    // ELK's answer (by local names) placed as the page draws it (by units and wires).
    function place(laid) {
      const out = { width: laid.width, height: laid.height, units: {}, groups: {}, edges: {} };
      const byLocal = new Map(units.map((u) => [local.get(u.id), u.id]));
      const groupOf = new Map(groups.map((g) => [groupName.get(g), g]));
      const boxes = new Map();
      for (const [id, [x, y, w, h]] of Object.entries(laid.nodes)) {
        if (byLocal.has(id)) {
          const unit = byLocal.get(id);
          boxes.set(unit, { x, y, w, h });
          if (stations.has(unit)) unfold(stations.get(unit), x, y, out);
          else out.units[unit] = { x, y, w, h };
        } else if (groupOf.has(id)) out.groups[groupOf.get(id)] = { x, y, w, h };
      }
      for (const [id, elkPoints] of Object.entries(laid.edges)) {
        const original = block.edges[Number(id.slice(1))];
        const [left, right] = ends.get(id);
        const points = [...elkPoints];
        // A wire of a station's consumer: from its box's side to the station's, at its row.
        if (stations.has(left) && points.length) points.unshift([out.units[left].x + out.units[left].w, points[0][1]]);
        if (stations.has(right) && points.length) points.push([out.units[right].x, points[points.length - 1][1]]);
        out.edges[original.id] = original.reverse ? points.reverse() : points;
      }
      return out;
    }
  }

  // What the page keeps of ELK's answer: each node's box and each edge's points, by the
  // block's local names.
  function compact(result) {
    const laid = { width: result.width, height: result.height, nodes: {}, edges: {} };
    function visit(node) {
      laid.nodes[node.id] = [node.x, node.y, node.width, node.height];
      (node.children || []).forEach(visit);
    }
    (result.children || []).forEach(visit);
    for (const edge of allEdges(result)) {
      const points = [];
      for (const s of edge.sections || []) {
        points.push([s.startPoint.x, s.startPoint.y]);
        (s.bendPoints || []).forEach((p) => points.push([p.x, p.y]));
        points.push([s.endPoint.x, s.endPoint.y]);
      }
      laid.edges[edge.id] = points;
    }
    return laid;
  }

  // Layouts kept by the browser (localStorage, per daemon address) from one load to the
  // next: a page opened again draws at once, without waiting for ELK to compile. Keyed by
  // the whole graph given to ELK (sizes, ports, wires, options) and ELK's version; the
  // most recent KEEP shapes are kept.
  function restore() {
    try {
      const saved = JSON.parse(localStorage.getItem(STORE) || "[]");
      return new Map(Array.isArray(saved) ? saved : []);
    } catch (_) {
      return new Map();
    }
  }
  let saving = null;
  function keep(shape, laid) {
    stored.delete(shape);
    stored.set(shape, laid);
    while (stored.size > KEEP) stored.delete(stored.keys().next().value);
    if (!saving) {
      saving = setTimeout(() => {
        saving = null;
        try { localStorage.setItem(STORE, JSON.stringify([...stored])); } catch (_) { /* full or off: laid out again next time */ }
      }, 0);
    }
    return laid;
  }

  function allEdges(node) {
    const found = [...(node.edges || [])];
    for (const child of node.children || []) found.push(...allEdges(child));
    return found;
  }

  // The block's units in the order ELK is given them: the spec's, with a NORTH provider
  // just before its consumer and a SOUTH one just after (ELK keeps the model order where
  // crossings do not decide).
  function orderUnits(block) {
    const rank = new Map(block.units.map((u, i) => [u.id, i]));
    for (const e of block.edges) {
      if (e.hint === "NORTH") rank.set(e.from.unit, rank.get(e.to.unit) - 0.5);
      else if (e.hint === "SOUTH") rank.set(e.from.unit, rank.get(e.to.unit) + 0.5);
    }
    return [...block.units].sort((a, b) => rank.get(a.id) - rank.get(b.id) || a.order - b.order);
  }

  // Blocks with a position hint on the plan's grid, in its rows and columns (each as wide
  // and tall as its largest block; two blocks of one place side by side; a row or column
  // nobody names takes no room). The others below it, in rows (shelves) about as wide as a
  // 16:10 screen would show them all.
  function pack(laid) {
    const all = { width: 0, height: 0, units: {}, groups: {}, edges: {} };
    function place(b, x, y) {
      for (const [id, r] of Object.entries(b.units)) all.units[id] = { ...r, x: r.x + x, y: r.y + y };
      for (const [id, r] of Object.entries(b.groups)) all.groups[id] = { ...r, x: r.x + x, y: r.y + y };
      for (const [id, pts] of Object.entries(b.edges)) all.edges[id] = pts.map(([px, py]) => [px + x, py + y]);
      all.width = Math.max(all.width, x + b.width);
      all.height = Math.max(all.height, y + b.height);
    }
    const places = new Map();
    for (const b of laid.filter((b) => b.position)) {
      const key = `${b.position.row} ${b.position.column}`;
      if (!places.has(key)) places.set(key, { ...b.position, blocks: [], w: -BLOCK_GAP, h: 0 });
      const p = places.get(key);
      p.blocks.push(b);
      p.w += BLOCK_GAP + b.width;
      p.h = Math.max(p.h, b.height);
    }
    const widths = new Map(), heights = new Map();
    for (const p of places.values()) {
      widths.set(p.column, Math.max(widths.get(p.column) || 0, p.w));
      heights.set(p.row, Math.max(heights.get(p.row) || 0, p.h));
    }
    const offsets = (sizes) => {
      const at = new Map();
      let sum = 0;
      for (const k of [...sizes.keys()].sort((a, b) => a - b)) { at.set(k, sum); sum += sizes.get(k) + BLOCK_GAP; }
      return [at, sum];
    };
    const [columnX] = offsets(widths), [rowY, planHeight] = offsets(heights);
    for (const p of places.values()) {
      let x = columnX.get(p.column);
      for (const b of p.blocks) { place(b, x, rowY.get(p.row)); x += b.width + BLOCK_GAP; }
    }
    const rest = laid.filter((b) => !b.position);
    const area = rest.reduce((sum, b) => sum + (b.width + BLOCK_GAP) * (b.height + BLOCK_GAP), 0);
    const widest = rest.reduce((w, b) => Math.max(w, b.width), 0);
    const target = Math.max(widest, all.width, Math.sqrt(area * 1.6));
    let x = 0, y = planHeight, row = 0;
    for (const b of rest) {
      if (x > 0 && x + b.width > target) { x = 0; y += row + BLOCK_GAP; row = 0; }
      place(b, x, y);
      row = Math.max(row, b.height);
      x += b.width + BLOCK_GAP;
    }
    return all;
  }

  window.WiredLayout = { compute, compass, ready, shapeKey, posting: () => posting };
})();
