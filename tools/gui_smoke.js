// Headless smoke test of the browser GUI (crates/openptv-gui/src/index.html) with jsdom:
// loads the page from a running `openptv gui`, checks that it renders without script errors,
// presses "Run" and waits for the pipeline, toggles the overlays and the detection tuning,
// moves the frame slider. jsdom loads no images, so the per-image overlays (targets,
// projected trajectories, epipolar curves) are not drawn here: their routes are tested in
// crates/openptv-gui/tests/api.rs.
//   npm install jsdom@24   (in this folder or globally)
//   openptv gui data/test_cavity --port 8765 --out /tmp/guiout &
//   node tools/gui_smoke.js http://127.0.0.1:8765
const { JSDOM, VirtualConsole } = require("jsdom");
const url = process.argv[2];
const vc = new VirtualConsole();
const errors = [];
vc.on("jsdomError", (e) => errors.push("jsdomError " + e.message));
vc.on("error", (e) => errors.push("console.error " + e));
(async () => {
  const html = await (await fetch(url + "/")).text();
  const dom = new JSDOM(html, { url, runScripts: "dangerously", virtualConsole: vc, pretendToBeVisual: true,
    beforeParse(w) {
      w.fetch = (u, o) => fetch(new URL(u, url), o);
      const calls = [];
      w.HTMLCanvasElement.prototype.getContext = function () {
        return new Proxy({}, { get: (t, k) => (k in t ? t[k] : (...a) => { calls.push(k); }), set: (t, k, v) => { t[k] = v; return true; } });
      };
      w.__calls = calls;
    } });
  const w = dom.window, $ = (id) => w.document.getElementById(id);
  const wait = (ms) => new Promise((r) => setTimeout(r, ms));
  await wait(1500);
  console.log("exp:", $("exp").textContent);
  console.log("tinfo:", $("tinfo").textContent);
  console.log("counts svg length:", $("counts").innerHTML.length);
  $("run").click();
  for (let i = 0; i < 40 && !/points/.test($("msg").textContent); i++) await wait(250);
  const msg = $("msg").textContent;
  console.log("msg:", msg);
  await wait(1500);
  console.log("tinfo after run:", $("tinfo").textContent);
  console.log("svg polylines:", (($("counts").innerHTML.match(/polyline/g)) || []).length);
  console.log("canvas calls:", w.__calls.length, [...new Set(w.__calls)].join(","));
  $("showtr").checked = true; $("showtr").dispatchEvent(new w.Event("change"));
  await wait(800);
  const epi = await (await fetch(url + "/api/epipolar?cam=0&x=640&y=512&n=10")).json();
  console.log("epipolar curves:", epi.curves.length);
  if (epi.curves.length !== 3) errors.push("epipolar: " + JSON.stringify(epi));
  $("t_g0").value = 40; $("t_apply").click();
  await wait(800);
  $("t_reset").click();
  await wait(500);
  $("slider").value = 10003; $("slider").dispatchEvent(new w.Event("input"));
  await wait(500);
  console.log("frame:", $("frame").value);
  console.log("errors:", errors.length ? errors : "none");
  const ok = errors.length === 0 && /3D points/.test(msg) && /trajectories/.test($("tinfo").textContent);
  console.log(ok ? "gui smoke test: ok" : "gui smoke test: FAILED");
  process.exit(ok ? 0 : 1);
})();
