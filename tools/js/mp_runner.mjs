// Runs Python code on real MicroPython 1.27 (WebAssembly port) for the test harness.
//
// Protocol: one JSON object per line on stdin, one JSON reply per line on stdout.
//   request: {"id": n, "files": {"/path": "<base64>"}, "code": "...", "heapsize": bytes}
//   reply:   {"id": n, "ok": bool, "stdout": "<base64>", "error": "<MicroPython traceback>"}
// Every request gets a fresh interpreter, so tests cannot leak state into each other.
// Timeouts are enforced by the caller (runPython is synchronous and cannot be interrupted
// from here): it kills this process and starts a new one.
import { loadMicroPython } from "@micropython/micropython-webassembly-pyscript";
import readline from "node:readline";

function mkdirs(FS, path) {
  const parts = path.split("/").filter(Boolean);
  parts.pop();
  let cur = "";
  for (const p of parts) {
    cur += "/" + p;
    try {
      FS.mkdir(cur);
    } catch (e) {
      // already exists
    }
  }
}

async function handle(req) {
  const out = [];
  const mp = await loadMicroPython({
    heapsize: req.heapsize || 2 * 1024 * 1024,
    linebuffer: false,
    stdout: (b) => out.push(b),
    stderr: (b) => out.push(b),
  });
  for (const [path, b64] of Object.entries(req.files || {})) {
    mkdirs(mp.FS, path);
    mp.FS.writeFile(path, Buffer.from(b64, "base64"));
  }
  let ok = true;
  let error = "";
  try {
    mp.runPython(req.code);
  } catch (e) {
    ok = false;
    error = e && e.message ? String(e.message) : String(e);
  }
  const bytes = Buffer.from(out.flat());
  return { id: req.id, ok, stdout: bytes.toString("base64"), error };
}

const rl = readline.createInterface({ input: process.stdin, terminal: false });
for await (const line of rl) {
  if (!line.trim()) continue;
  let reply;
  try {
    reply = await handle(JSON.parse(line));
  } catch (e) {
    reply = { id: null, ok: false, stdout: "", error: "runner: " + String(e) };
  }
  process.stdout.write(JSON.stringify(reply) + "\n");
}
