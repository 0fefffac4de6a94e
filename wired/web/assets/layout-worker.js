// The page's layout engine, off the page's thread: ELK (elk.bundled.js, vendored) loaded in
// this worker. The 1.6 MB engine compiles here while the page reads the cell, and a layout
// never blocks scrolling, search or the stream's deltas.
//
// ELK's bundle carries its own worker half: constructing an ELK in a worker evaluates it,
// and it then answers this worker's messages in ELK's protocol ({id, cmd: "layout", graph}
// -> {id, data} or {id, error}), which layout.js speaks. Only the layered algorithm is
// registered (the page uses no other; registering all nine costs time at every load).
"use strict";
importScripts("/assets/elk.bundled.js");
new ELK({ algorithms: ["layered"] });
