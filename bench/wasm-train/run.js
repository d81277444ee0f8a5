// Times policy training in wasm (simd128) under Node; see src/lib.rs.
// Usage: node run.js <pkg dir> [quick]
// Prints one line per case and a final line `wasm_train_samples_per_s=<x>`.
const path = require("path");
const pkg = require(path.resolve(process.argv[2], "tawdi_wasm_train.js"));
const quick = process.argv.includes("quick");
const repeats = quick ? 3 : 7;
const median = (v) => { const s = [...v].sort((a, b) => a - b); const n = s.length; return n % 2 ? s[(n - 1) / 2] : (s[n / 2 - 1] + s[n / 2]) / 2; };
let headline = null;
for (const [act, relu] of [["tanh", false], ["relu", true]]) {
  for (const [n, epochs0] of [[12000, 20], [120000, 2]]) {
    const epochs = quick ? Math.ceil(epochs0 / 2) : epochs0;
    const wall = [], cpu = [];
    let sum = "";
    for (let r = 0; r < repeats; r++) {
      const b = new pkg.Bench(n, epochs, relu);
      const c0 = process.cpuUsage();
      const t0 = performance.now();
      sum = b.run();
      const dt = (performance.now() - t0) / 1e3;
      const c = process.cpuUsage(c0);
      b.free();
      wall.push((n * epochs) / dt);
      cpu.push((n * epochs) / ((c.user + c.system) / 1e6));
    }
    const w = median(wall), c = median(cpu);
    console.log(`wasm train ${act} n = ${n}: ${(w / 1e6).toFixed(3)} M samples/s wall, ${(c / 1e6).toFixed(3)} M samples/s on-CPU; policy fnv1a ${sum}`);
    if (act === "tanh" && n === 12000) headline = c;
  }
}
console.log(`wasm_train_samples_per_s=${headline}`);
