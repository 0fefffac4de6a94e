// The page's layout: where each machine, group and wire goes, computed by ELK (elkjs, vendored
// as elk.bundled.js) with its layered algorithm: providers to the left of their consumers,
// wires routed orthogonally between the boxes, never through one.
//
// The cell is cut into blocks (what wires or a group join); each block is laid out on its
// own and the blocks are packed in rows, so 25 independent cells make a grid, not a column
// 25 cells tall. A block's layout is kept by its shape (sizes, ports, wires, names left
// out): the identical cells of a line are laid out once.
//
// Hints: a group (the spec's `group`) is laid out as one box; a required capability named
// after a compass side says where its provider stands (EAST_*: to the right, the line
// flowing on; WEST_*: to the left; NORTH_*/SOUTH_*: above or below, as the lab cell's
// turntables name their neighbours).
"use strict";
(function () {
  const elk = new ELK();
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
    const laid = [];
    for (const block of blocks.values()) laid.push(await layBlock(block));
    return pack(laid);
  }

  // One block: ELK's graph with local names (n0, n1, ... in the block's order), so that
  // blocks of the same shape share a layout.
  async function layBlock(block) {
    const units = orderUnits(block);
    const local = new Map(units.map((u, i) => [u.id, `n${i}`]));
    const groups = [...new Set(units.map((u) => u.group).filter(Boolean))];
    const groupName = new Map(groups.map((g, i) => [g, `g${i}`]));
    const nodes = new Map(units.map((u) => [u.id, { id: local.get(u.id), width: u.w, height: u.h, ports: [], layoutOptions: { "elk.portConstraints": "FIXED_POS" } }]));
    const ports = new Set();
    function port(end, side) {
      const node = nodes.get(end.unit);
      if (end.y === null || end.y === undefined) return node.id;
      const id = `${node.id}:${side}:${end.y}`;
      if (!ports.has(id)) {
        ports.add(id);
        node.ports.push({ id, x: side === "E" ? node.width : 0, y: end.y, width: 0, height: 0, layoutOptions: { "elk.port.side": side === "E" ? "EAST" : "WEST" } });
      }
      return id;
    }
    const edges = block.edges.map((e, i) => {
      // ELK's sources go left of its targets: the provider, unless the name says east.
      const [left, right] = e.reverse ? [e.to, e.from] : [e.from, e.to];
      return { id: `e${i}`, sources: [port(left, "E")], targets: [port(right, "W")] };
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
    const shape = JSON.stringify(graph);
    let result = shapes.get(shape);
    if (!result) {
      result = await elk.layout(JSON.parse(shape));
      shapes.set(shape, result);
    }
    const out = { width: result.width, height: result.height, units: {}, groups: {}, edges: {} };
    const byLocal = new Map(units.map((u) => [local.get(u.id), u.id]));
    const groupOf = new Map(groups.map((g) => [groupName.get(g), g]));
    function visit(node) {
      if (byLocal.has(node.id)) out.units[byLocal.get(node.id)] = { x: node.x, y: node.y, w: node.width, h: node.height };
      else if (groupOf.has(node.id)) out.groups[groupOf.get(node.id)] = { x: node.x, y: node.y, w: node.width, h: node.height };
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
      const original = block.edges[Number(edge.id.slice(1))];
      if (original.reverse) points.reverse();
      out.edges[original.id] = points;
    }
    return out;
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

  // Blocks in rows (shelves) about as wide as a 16:10 screen would show them all.
  function pack(laid) {
    const area = laid.reduce((sum, b) => sum + (b.width + BLOCK_GAP) * (b.height + BLOCK_GAP), 0);
    const widest = laid.reduce((w, b) => Math.max(w, b.width), 0);
    const target = Math.max(widest, Math.sqrt(area * 1.6));
    const all = { width: 0, height: 0, units: {}, groups: {}, edges: {} };
    let x = 0, y = 0, row = 0;
    for (const b of laid) {
      if (x > 0 && x + b.width > target) { x = 0; y += row + BLOCK_GAP; row = 0; }
      for (const [id, r] of Object.entries(b.units)) all.units[id] = { ...r, x: r.x + x, y: r.y + y };
      for (const [id, r] of Object.entries(b.groups)) all.groups[id] = { ...r, x: r.x + x, y: r.y + y };
      for (const [id, pts] of Object.entries(b.edges)) all.edges[id] = pts.map(([px, py]) => [px + x, py + y]);
      all.width = Math.max(all.width, x + b.width);
      row = Math.max(row, b.height);
      x += b.width + BLOCK_GAP;
    }
    all.height = y + row;
    return all;
  }

  window.WiredLayout = { compute, compass, shapes };
})();
