// The virtual board: real MicroPython 1.27 (WebAssembly) running the capskin firmware unchanged,
// stepped by the host, with the board's serial stream carried over stdin/stdout.
//
// Messages both ways on stdin/stdout: [type u8][length u32 LE][payload].
//   host -> bridge:
//     'F' file    u16 LE path length, path (UTF-8), file bytes     (before 'B' or any time)
//     'B' boot    JSON {heapsize}: power on (runs main.py if present, else the REPL)
//     'S' serial  bytes the host wrote to the board's serial port
//     'T' tick    f64 t_us, then f64 capacitance (pF) per channel: advance time, one App.step()
//     'Q' quit
//   bridge -> host:
//     'S' serial  bytes the board wrote
//     'A' ack     JSON {mode, step_us}: after each 'T' ("app" = firmware running, "repl")
//     'L' log     text for the host's log (boot events, internal errors)
// runPython is synchronous, so the firmware cannot run its own loop here: main.py is imported as
// a module and its App is stepped once per tick (tools/js/vboard_glue.py). When the App stops
// (host `stop`), raises, or there is no main.py, the REPL takes the stream, friendly and
// raw, as on a board, so mpremote works. Three differences of the wasm port are smoothed over:
// the raw-paste probe gets "R\x00" (mpremote falls back to the raw REPL), a soft reset boots a
// fresh interpreter with the files carried over, and Emscripten errno numbers in REPL tracebacks
// are shown as the Linux/MicroPython ones mpremote understands.
import { loadMicroPython } from "@micropython/micropython-webassembly-pyscript";
import fs from "node:fs";
import path from "node:path";
import { fileURLToPath } from "node:url";

const HERE = path.dirname(fileURLToPath(import.meta.url));
const GLUE = fs.readFileSync(path.join(HERE, "vboard_glue.py"), "utf8");
const TICKS_PERIOD = 2 ** 30;
// Emscripten errno -> MicroPython (Linux) errno, with the names mpremote looks for.
const ERRNO = {
  44: [2, "ENOENT"], 20: [17, "EEXIST"], 54: [20, "ENOTDIR"], 31: [21, "EISDIR"],
  28: [22, "EINVAL"], 55: [39, "ENOTEMPTY"], 51: [28, "ENOSPC"], 2: [13, "EACCES"],
};

let mp = null;
let files = new Map(); // path -> Uint8Array, the board's flash between interpreters
let heapsize = 2 * 1024 * 1024;
let mode = "off"; // "off" | "app" | "repl"
let rawRepl = false;
let vboard = null;
let rx = []; // serial bytes waiting for the firmware's readinto
let tx = []; // bytes the board wrote since the last flush
let held = []; // bytes of a possible raw-paste probe (^E A ^A)
let lastTUs = 0;

function send(type, payload) {
  const head = Buffer.alloc(5);
  head[0] = type.charCodeAt(0);
  head.writeUInt32LE(payload.length, 1);
  process.stdout.write(Buffer.concat([head, Buffer.from(payload)]));
}
const log = (text) => send("L", Buffer.from(text, "utf8"));
const emit = (text) => { for (const b of Buffer.from(text, "latin1")) tx.push(b); };

function flushTx() {
  if (!tx.length) return;
  let out = Buffer.from(tx);
  tx = [];
  if (mode === "repl") {
    out = Buffer.from(out.toString("latin1").replace(/OSError: (\d+)(\r?\n)/g, (m, n, eol) =>
      ERRNO[n] ? `OSError: [Errno ${ERRNO[n][0]}] ${ERRNO[n][1]}${eol}` : m), "latin1");
  }
  send("S", out);
}

function mkdirs(FS, p) {
  let cur = "";
  for (const part of p.split("/").filter(Boolean).slice(0, -1)) {
    cur += "/" + part;
    try { FS.mkdir(cur); } catch (e) { /* exists */ }
  }
}

function snapshotFiles() {
  // Carry the filesystem over a soft reset (MEMFS lives and dies with the interpreter).
  const out = new Map();
  const walk = (dir) => {
    for (const name of mp.FS.readdir(dir)) {
      if (name === "." || name === "..") continue;
      const p = (dir === "/" ? "" : dir) + "/" + name;
      if (p === "/dev" || p === "/proc") continue;
      const st = mp.FS.stat(p);
      if (mp.FS.isDir(st.mode)) { out.set(p + "/", null); walk(p); }
      else out.set(p, mp.FS.readFile(p));
    }
  };
  walk("/");
  return out;
}

const host = {
  rx_avail: () => rx.length,
  rx_take: (n) => Uint8Array.from(rx.splice(0, Math.min(n, rx.length))),
};

async function boot(soft) {
  if (mp) files = snapshotFiles();
  mp = await loadMicroPython({
    heapsize, linebuffer: false,
    stdout: (b) => { for (const c of b) tx.push(c); },
    stderr: (b) => { for (const c of b) tx.push(c); },
  });
  for (const [p, data] of files) {
    if (data === null) { mkdirs(mp.FS, p + "x"); continue; }
    mkdirs(mp.FS, p);
    mp.FS.writeFile(p, data);
  }
  mp.registerJsModule("_vboard_host", host);
  mp.runPython(GLUE + "\nimport _vboard_host\n_vboard = _VBoard(_vboard_host)\n");
  vboard = mp.globals.get("_vboard");
  rx = [];
  if (soft && rawRepl) { // a soft reset from the raw REPL stays there and skips main.py
    enterRepl(false);
    for (const c of Buffer.from("\r\x01")) mp.replProcessChar(c);
    rawRepl = true;
    tx = [];
    emit("MPY: soft reboot\r\nraw REPL; CTRL-B to exit\r\n>");
    return;
  }
  if (soft) emit("MPY: soft reboot\r\n");
  if (files.has("/boot.py")) runScript("import os\nexec(open('boot.py').read())");
  if (files.has("/main.py")) {
    try {
      if (vboard.boot(lastTUs % TICKS_PERIOD)) { mode = "app"; log("firmware running"); return; }
    } catch (e) {
      emitTraceback(e);
    }
  }
  enterRepl(true);
}

function runScript(code) {
  try { mp.runPython(code); } catch (e) { emitTraceback(e); }
}

function emitTraceback(e) {
  const msg = e && e.message ? String(e.message) : String(e);
  emit(msg.replace(/\r?\n/g, "\r\n"));
  if (!msg.endsWith("\n")) emit("\r\n");
}

function enterRepl(banner) {
  mode = "repl";
  rawRepl = false;
  const before = tx.length;
  mp.replInit();
  if (!banner) tx.length = before;
}

function stopApp() {
  vboard.app = null;
  log("firmware stopped");
  enterRepl(true);
}

async function replByte(c) {
  // Hold ^E A ^A (mpremote's raw-paste probe) and answer "not supported".
  if (rawRepl && (held.length || c === 0x05)) {
    held.push(c);
    const probe = [0x05, 0x41, 0x01];
    if (held.every((b, i) => b === probe[i])) {
      if (held.length === 3) { held = []; emit("R\x00"); }
      return;
    }
    const pending = held;
    held = [];
    for (const b of pending) await replFeed(b);
    return;
  }
  await replFeed(c);
}

async function replFeed(c) {
  if (!rawRepl && c === 0x01) rawRepl = true;
  else if (rawRepl && c === 0x02) rawRepl = false;
  if (mp.replProcessChar(c) !== 0) {
    flushTx();
    await boot(true);
  }
}

async function onSerial(data) {
  for (let i = 0; i < data.length; i++) {
    // While the firmware runs every byte is its input, Ctrl-C included (usb_serial.py turns the
    // interrupt character off because command frames may contain 0x03): a host `stop` ends it.
    if (mode === "app") rx.push(data[i]);
    else if (mode === "repl") {
      await replByte(data[i]);
    }
  }
}

function onTick(payload) {
  const tUs = payload.readDoubleLE(0);
  lastTUs = tUs;
  const caps = [];
  for (let o = 8; o + 8 <= payload.length; o += 8) caps.push(payload.readDoubleLE(o));
  const t0 = process.hrtime.bigint();
  if (mode === "app") {
    try {
      if (!vboard.tick(Math.round(tUs) % TICKS_PERIOD, ...caps)) stopApp();
    } catch (e) {
      emitTraceback(e);
      stopApp();
    }
  }
  const stepUs = Number(process.hrtime.bigint() - t0) / 1000;
  flushTx();
  send("A", Buffer.from(JSON.stringify({ mode, step_us: stepUs })));
}

async function handle(type, payload) {
  switch (type) {
    case "F": {
      const n = payload.readUInt16LE(0);
      const p = payload.subarray(2, 2 + n).toString("utf8");
      const data = new Uint8Array(payload.subarray(2 + n));
      files.set(p, data);
      if (mp) { mkdirs(mp.FS, p); mp.FS.writeFile(p, data); }
      break;
    }
    case "B": {
      const opts = JSON.parse(payload.toString("utf8") || "{}");
      if (opts.heapsize) heapsize = opts.heapsize;
      await boot(false);
      break;
    }
    case "S": if (mp) await onSerial(payload); break;
    case "T": if (mp) onTick(payload); break;
    case "Q": flushTx(); process.exit(0);
    default: log(`unknown message type ${JSON.stringify(type)}`);
  }
  flushTx();
}

// Read framed messages from stdin and handle them strictly in order (boots are async).
let inbuf = Buffer.alloc(0);
let chain = Promise.resolve();
process.stdin.on("data", (chunk) => {
  inbuf = inbuf.length ? Buffer.concat([inbuf, chunk]) : chunk;
  while (inbuf.length >= 5) {
    const len = inbuf.readUInt32LE(1);
    if (inbuf.length < 5 + len) break;
    const type = String.fromCharCode(inbuf[0]);
    const payload = Buffer.from(inbuf.subarray(5, 5 + len));
    inbuf = inbuf.subarray(5 + len);
    chain = chain.then(() => handle(type, payload)).catch((e) => {
      log("bridge error: " + (e && e.stack ? e.stack : String(e)));
    });
  }
});
process.stdin.on("end", () => { chain.then(() => process.exit(0)); });
