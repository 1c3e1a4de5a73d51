// The virtual board: real MicroPython 1.27 (WebAssembly) running the capskin firmware unchanged,
// stepped by the host, with the board's serial stream carried over stdin/stdout.
//
// Messages both ways on stdin/stdout: [type u8][length u32 LE][payload].
//   host -> bridge:
//     'F' file    u16 LE path length, path (UTF-8), file bytes     (before 'B' or any time)
//     'B' boot    JSON {heapsize}: power on (runs main.py if present, else the REPL)
//     'S' serial  bytes the host wrote to the board's serial port
//     'T' ticks   u16 K, u16 n, then K times (f64 t_us, n f64 capacitances in pF): for each, advance
//                 time and run one App.step(); K > 1 saves a pipe round trip per step
//     'Q' quit
//   bridge -> host:
//     'S' serial  bytes the firmware wrote (its frame stream: the host may drop them unread)
//     'R' serial  bytes written while the REPL had the port (never dropped: mpremote waits for them)
//     'A' ack     JSON {mode, step_us, channels}: after each 'T' ("app" = firmware running, "repl")
//     'L' log     text for the host's log (boot events, internal errors)
// runPython is synchronous, so the firmware cannot run its own loop here: main.py is imported as
// a module and its App is stepped once per tick (tools/js/vboard_glue.py). When the App stops
// (host `stop`), raises, or there is no main.py, the REPL takes the stream, friendly and
// raw, as on a board, so mpremote works. Three differences of the wasm port are smoothed over:
// the raw-paste probe gets "R\x00" (mpremote falls back to the raw REPL), a soft reset clears the
// interpreter (see RESET), and Emscripten errno numbers in REPL tracebacks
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
let files = new Map(); // path -> Uint8Array, the board's flash until the first boot
let heapsize = 2 * 1024 * 1024;
let mode = "off"; // "off" | "app" | "repl"
let rawRepl = false;
let vboard = null;
let vboardTick = null;
let rx = []; // serial bytes waiting for the firmware's readinto
let tx = []; // bytes the board wrote since the last flush
let held = []; // bytes of a possible raw-paste probe (^E A ^A)
let lastTUs = 0;
let lastChannels = 0;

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
  send(mode === "app" ? "S" : "R", out);
}

function mkdirs(FS, p) {
  let cur = "";
  for (const part of p.split("/").filter(Boolean).slice(0, -1)) {
    cur += "/" + part;
    try { FS.mkdir(cur); } catch (e) { /* exists */ }
  }
}

const host = {
  rx_avail: () => rx.length,
  rx_take: (n) => Uint8Array.from(rx.splice(0, Math.min(n, rx.length))),
};

// A soft reset stays in the same interpreter: modules and globals are dropped and collected, the
// files are kept (MEMFS), the heap is not re-initialised. A second wasm instance in this process
// would share the runtime's proxy tables (globalThis.proxy_js_*) with the first, whose pending
// PyProxy finalizers then free objects in the new heap: "memory access out of bounds" at random.
const RESET = `
def _soft_reset():
    import sys, gc, os, micropython
    for k in list(sys.modules):
        del sys.modules[k]
    g = globals()
    for k in list(g):
        if k != "__name__":
            del g[k]
    os.chdir("/")
    micropython.kbd_intr(3)
    gc.collect()
_soft_reset()
`;

function exists(p) {
  try { mp.FS.stat(p); return true; } catch (e) { return false; }
}

async function boot(soft) {
  if (!mp) {
    mp = await loadMicroPython({
      heapsize, linebuffer: false,
      stdout: (b) => { for (const c of b) tx.push(c); },
      stderr: (b) => { for (const c of b) tx.push(c); },
    });
    for (const [p, data] of files) {
      mkdirs(mp.FS, p);
      mp.FS.writeFile(p, data);
    }
  } else {
    const before = tx.length;
    runScript(RESET);
    tx.length = before;
  }
  mp.registerJsModule("_vboard_host", host);
  mp.runPython(GLUE + "\nimport _vboard_host\n_vboard = _VBoard(_vboard_host)\n");
  vboard = mp.globals.get("_vboard");
  vboardTick = vboard.tick; // one proxy per boot, not one per step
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
  if (exists("/boot.py")) runScript("exec(open('/boot.py').read())");
  if (exists("/main.py")) {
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
  const k = payload.readUInt16LE(0);
  const n = payload.readUInt16LE(2);
  const t0 = process.hrtime.bigint();
  let steps = 0;
  let channels = 0;
  for (let j = 0, o = 4; j < k && o + 8 * (n + 1) <= payload.length; j++, o += 8 * (n + 1)) {
    const tUs = payload.readDoubleLE(o);
    lastTUs = tUs;
    if (mode !== "app") continue;
    const caps = new Array(n);
    for (let c = 0; c < n; c++) caps[c] = payload.readDoubleLE(o + 8 + 8 * c);
    steps++;
    try {
      channels = vboardTick(Math.round(tUs) % TICKS_PERIOD, ...caps);
      if (!channels) stopApp();
    } catch (e) {
      emitTraceback(e);
      stopApp();
    }
  }
  const stepUs = Number(process.hrtime.bigint() - t0) / 1000;
  flushTx();
  if (mode !== "app") channels = 0;
  else if (!steps) channels = lastChannels;
  lastChannels = channels;
  send("A", Buffer.from(JSON.stringify({ mode, step_us: stepUs, steps, channels })));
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
