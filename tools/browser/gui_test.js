// Real-browser test of openptv's GUI (crates/openptv-gui/src/index.html): headless
// Chromium (Debian's /usr/bin/chromium) driven by playwright-core.
//
//   node tools/browser/gui_test.js OPENPTV_BINARY ARTIFACTS_DIR
//
// Starts `openptv gui data/test_cavity --port 0 --out TMP`, reads the address with the token
// from its first line, and checks in a fresh browser profile:
//  * the page opened without the token is refused (403), and so is the address with the
//    token under a foreign host name that resolves to 127.0.0.1 (DNS rebinding);
//  * with the token: no console errors, no failed requests, every camera image loads and the
//    targets overlay is drawn on it, the token leaves the address bar; "Run pipeline" runs to
//    its end, writes its files under --out, and the trajectories and counts appear;
//  * after that, a page of another origin that posts a form to /api/run is refused (403) and
//    starts no run; without the cookie the page is refused again;
//  * the Parameters workspace, on a copy of test_cavity in a temporary folder with its own
//    GUI: invalid values (text in a number field, a negative pixel count) show their errors
//    at the fields and change no file; a higher grey threshold for camera 1 (targ_rec.par)
//    is saved, and the page's Run then finds fewer targets in camera 1 (the others as
//    before); a narrower x velocity range (track.par) is saved, and the next Run links fewer
//    particles with the same targets.
// Screenshots: ARTIFACTS_DIR/*.png. Exit status 0 when every check passed.
"use strict";
const { chromium } = require("playwright-core");
const { spawn } = require("node:child_process");
const fs = require("node:fs");
const http = require("node:http");
const os = require("node:os");
const path = require("node:path");
const readline = require("node:readline");

const [binary, artifacts] = process.argv.slice(2);
if (!binary || !artifacts) {
  console.error("usage: node gui_test.js OPENPTV_BINARY ARTIFACTS_DIR");
  process.exit(2);
}
const repo = path.resolve(__dirname, "../..");
const chromiumPath = process.env.CHROMIUM || "/usr/bin/chromium";
fs.mkdirSync(artifacts, { recursive: true });
const tmp = fs.mkdtempSync(path.join(os.tmpdir(), "openptv-gui-test-"));
const out = path.join(tmp, "out");

let passed = 0, failed = 0;
function check(ok, what, detail) {
  if (ok) { passed++; console.log(`ok: ${what}`); }
  else { failed++; console.log(`FAILED: ${what}${detail === undefined ? "" : ": " + detail}`); }
}

/** Starts the GUI on `exp` (results under `outDir`); resolves with { proc, url, base, token }
 * once its first line is read. */
function startGui(exp = path.join(repo, "data/test_cavity"), outDir = out) {
  const proc = spawn(binary, ["gui", exp, "--port", "0", "--out", outDir],
    { stdio: ["ignore", "pipe", "pipe"] });
  proc.stderr.on("data", (d) => process.stderr.write("[openptv gui] " + d));
  return new Promise((resolve, reject) => {
    const timer = setTimeout(() => reject(new Error("openptv gui printed no address in 60 s")), 60000);
    proc.on("exit", (code) => reject(new Error(`openptv gui exited (${code}) before printing its address`)));
    readline.createInterface({ input: proc.stdout }).once("line", (line) => {
      clearTimeout(timer);
      console.log("first line: " + line.replace(/token=[0-9a-f]+/, "token=..."));
      const m = /^(http:\/\/(127\.0\.0\.1:\d+))\/\?token=([0-9a-f]{32,})(\s|$)/.exec(line);
      if (!m) reject(new Error("first line holds no http://127.0.0.1:PORT/?token=HEX: " + line));
      else resolve({ proc, url: m[0].trim(), base: m[1], hostPort: m[2], token: m[3] });
    });
  });
}

/** GET/POST with the token in the Authorization header (no browser), as JSON. */
async function api(gui, route, method = "GET") {
  const r = await fetch(gui.base + route, { method, headers: { Authorization: "token " + gui.token } });
  return { status: r.status, json: await r.json() };
}

/** A page of another origin (another port of 127.0.0.1) that posts a form to /api/run. */
function startAttacker(target) {
  const html = `<!doctype html><title>elsewhere</title>
<form id="f" method="POST" action="${target}/api/run?first=10001&last=10001"></form>
<script>document.getElementById("f").submit();</script>`;
  const srv = http.createServer((_, res) => { res.writeHead(200, { "Content-Type": "text/html" }); res.end(html); });
  return new Promise((resolve) => srv.listen(0, "127.0.0.1", () => resolve(srv)));
}

const wait = (ms) => new Promise((r) => setTimeout(r, ms));

/** The files of `dir` (not recursive): name -> content. */
function snapshot(dir) {
  const o = {};
  for (const f of fs.readdirSync(dir).sort()) {
    const p = path.join(dir, f);
    if (fs.statSync(p).isFile()) o[f] = fs.readFileSync(p, "latin1");
  }
  return o;
}
const sameFiles = (a, b) => JSON.stringify(a) === JSON.stringify(b);
/** The target count of a `_targets` file (its first line). */
const targetCount = (file) => parseInt(fs.readFileSync(file, "utf8").split("\n")[0], 10);

/** Clicks the page's Run and waits (through the API) until that run has finished. */
async function runOnPage(page, gui) {
  const before = (await api(gui, "/api/run")).json;
  await page.click("#run");
  const t0 = Date.now();
  for (;;) {
    await wait(300);
    const s = (await api(gui, "/api/run")).json;
    if (!s.running && s.runs > before.runs) return s;
    if (Date.now() - t0 > 180000) throw new Error("run did not finish in 180 s: " + JSON.stringify(s));
  }
}

(async () => {
  const gui = await startGui();
  const profile = fs.mkdtempSync(path.join(tmp, "profile-"));
  const context = await chromium.launchPersistentContext(profile, {
    executablePath: chromiumPath,
    headless: true,
    viewport: { width: 1400, height: 1000 },
    args: ["--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
      "--disable-background-networking", "--disable-component-update", "--disable-sync",
      "--disable-dev-shm-usage", "--host-resolver-rules=MAP rebind.test 127.0.0.1"],
  });
  try {
    // 1. Without the token: 403, and the page shows why.
    {
      const p = await context.newPage();
      const r = await p.goto(gui.base + "/");
      check(r.status() === 403, "page without the token: 403", r.status());
      check(/token/.test(await p.textContent("body")), "the 403 page names the token");
      await p.screenshot({ path: path.join(artifacts, "1-no-token-403.png") });
      const r2 = await p.goto(gui.base + "/?token=" + "0".repeat(48));
      check(r2.status() === 403, "page with a wrong token: 403", r2.status());
      // DNS rebinding: a foreign name that resolves to 127.0.0.1, even with the token.
      const port = gui.hostPort.split(":")[1];
      const r3 = await p.goto(`http://rebind.test:${port}/?token=${gui.token}`);
      check(r3.status() === 403, "page under a foreign host name (DNS rebinding): 403", r3.status());
      await p.close();
    }

    // 2. With the token.
    const page = await context.newPage();
    const problems = [];
    page.on("console", (m) => { if (m.type() === "error" || m.type() === "warning") problems.push(`console.${m.type()}: ${m.text()}`); });
    page.on("pageerror", (e) => problems.push("page error: " + e.message));
    page.on("requestfailed", (r) => problems.push(`request failed: ${r.url()} ${r.failure() && r.failure().errorText}`));
    const images = [];
    page.on("response", (r) => {
      const u = new URL(r.url());
      if (r.status() >= 400) problems.push(`HTTP ${r.status()}: ${u.pathname}${u.search}`);
      if (u.pathname === "/api/image") images.push([r.status(), r.headers()["content-type"]]);
    });
    const resp = await page.goto(gui.url);
    check(resp.status() === 200, "page with the token: 200", resp.status());
    check(!/token=/.test(page.url()), "the token left the address bar", page.url());
    const cookies = await context.cookies(gui.base);
    const c = cookies.find((k) => k.name.startsWith("openptv-gui-token-"));
    check(c && c.httpOnly && c.sameSite === "Strict", "cookie HttpOnly, SameSite=Strict", JSON.stringify(c));
    await page.waitForLoadState("networkidle");  // no request of the first load cut short
    images.length = 0;
    const reloaded = await page.reload();
    check(reloaded.status() === 200 && new URL(page.url()).search === "",
      "reload of / without the token in the address (the cookie): 200", reloaded.status());
    await page.waitForFunction(() => document.getElementById("exp").textContent.length > 0, null, { timeout: 30000 });
    const ncams = await page.evaluate(() => E.num_cams);
    // The targets overlay: each camera's canvas gets its title once the targets are drawn.
    await page.waitForFunction((n) => Array.from({ length: n }, (_, c) => document.getElementById("cam" + c))
      .every((cv) => /targets/.test(cv.title)), ncams, { timeout: 60000 });
    check(images.length === ncams && images.every(([s, t]) => s === 200 && t === "image/png"),
      `${ncams} camera images loaded (PNG)`, JSON.stringify(images));
    // Pixels: the image is grey (r = g = b), the overlay's crosses are coloured.
    const pix = await page.evaluate((n) => Array.from({ length: n }, (_, c) => {
      const cv = document.getElementById("cam" + c), d = cv.getContext("2d").getImageData(0, 0, cv.width, cv.height).data;
      let lit = 0, coloured = 0;
      for (let i = 0; i < d.length; i += 4) {
        if (d[i] + d[i + 1] + d[i + 2] > 30) lit++;
        if (Math.abs(d[i] - d[i + 1]) > 80 || Math.abs(d[i + 2] - d[i + 1]) > 80) coloured++;
      }
      return { title: cv.title, lit, coloured };
    }), ncams);
    console.log("canvases: " + JSON.stringify(pix));
    check(pix.every((p) => p.lit > 10000), "every camera image is drawn (lit pixels)");
    check(pix.every((p) => p.coloured > 1000 && /^\d+ targets/.test(p.title) && !/^0 /.test(p.title)),
      "every camera has its targets overlay drawn");
    const thresholds = await page.evaluate((n) => Array.from({ length: n }, (_, c) => document.getElementById("t_g" + c).value), ncams);
    check(thresholds.every((v) => /^\d+$/.test(v)), "detection tuning shows every camera's threshold", JSON.stringify(thresholds));
    await page.screenshot({ path: path.join(artifacts, "2-loaded.png"), fullPage: true });

    // 3. Run the pipeline from the page.
    await page.click("#run");
    await page.waitForFunction(() => /3D points/.test(document.getElementById("msg").textContent)
      || document.getElementById("msg").className === "err", null, { timeout: 180000 });
    const msg = await page.textContent("#msg");
    check(/3D points/.test(msg) && !(await page.isDisabled("#run")), "Run pipeline finished", msg);
    await page.waitForFunction(() => /^\d+ trajectories/.test(document.getElementById("tinfo").textContent), null, { timeout: 60000 });
    const tinfo = await page.textContent("#tinfo");
    check(/^[1-9]\d* trajectories/.test(tinfo), "trajectories shown after the run", tinfo);
    const polylines = await page.$$eval("#counts polyline", (l) => l.length);
    check(polylines >= ncams + 2, "per-frame counts drawn (targets, points, links)", polylines);
    const written = ["res/rt_is.10001", "res/ptv_is.10004", "res/added.10002", "img/cam1.10001_targets"]
      .filter((f) => !fs.existsSync(path.join(out, f)));
    check(written.length === 0, "the run wrote its files under --out", "missing " + written);
    await page.check("#showtr");
    await wait(1500);
    // Click the target of camera 1 nearest the image centre: its epipolar curves in the
    // other cameras.
    const [imx, imy] = await page.evaluate(() => [E.imx, E.imy]);
    const t0 = await page.evaluate(([cx, cy]) => targetsCache[0].reduce((b, t) =>
      Math.hypot(t[0] - cx, t[1] - cy) < Math.hypot(b[0] - cx, b[1] - cy) ? t : b), [imx / 2, imy / 2]);
    const box = await page.locator("#cam0").boundingBox();
    await page.mouse.click(box.x + t0[0] * box.width / imx, box.y + t0[1] * box.height / imy);
    await page.waitForFunction(() => /target at/.test(document.getElementById("info").textContent), null, { timeout: 30000 });
    await wait(1500);
    check(/camera 1, frame \d+: target at/.test(await page.textContent("#info")), "a clicked target shows its values");
    await page.screenshot({ path: path.join(artifacts, "3-after-run.png"), fullPage: true });
    // Detection tuning: a higher threshold for camera 1 finds fewer targets; back to the files.
    const fileCount = parseInt(await page.getAttribute("#cam0", "title"), 10);
    await page.fill("#t_g0", "40");
    await page.click("#t_apply");
    await page.waitForFunction(() => /\(detected\)/.test(document.getElementById("cam0").title), null, { timeout: 60000 });
    const tuned = parseInt(await page.getAttribute("#cam0", "title"), 10);
    check(tuned > 0 && tuned < fileCount, "tuning: threshold 40 finds fewer targets", `${tuned} vs ${fileCount}`);
    await page.click("#t_reset");
    await page.waitForFunction(() => /\(file\)/.test(document.getElementById("cam0").title), null, { timeout: 60000 });
    // Another frame: the frame field moves the images, the targets follow.
    await page.fill("#frame", "10003");
    await page.dispatchEvent("#frame", "change");
    await page.waitForFunction(() => targetsCache[0] && document.getElementById("slider").value === "10003", null, { timeout: 30000 });
    await wait(1500);
    check((await page.inputValue("#slider")) === "10003", "frame 10003 shown");
    check(problems.length === 0, "no console errors, warnings or failed requests", JSON.stringify(problems));
    await page.close();

    // 4. Cross-site form POST to /api/run: refused, no run started.
    const before = await api(gui, "/api/run");
    const attacker = await startAttacker(gui.base);
    const p = await context.newPage();
    const refused = p.waitForResponse((r) => r.url().startsWith(gui.base + "/api/run"), { timeout: 30000 });
    await p.goto(`http://127.0.0.1:${attacker.address().port}/`);
    const rr = await refused;
    check(rr.status() === 403 && rr.request().method() === "POST", "cross-site form POST to /api/run: 403", rr.status());
    await wait(500);
    const after = await api(gui, "/api/run");
    check(after.status === 200 && !after.json.running && after.json.message === before.json.message,
      "no run started by the cross-site POST", JSON.stringify(after.json));
    attacker.close();
    await p.close();

    // 5. Without the cookie the page is refused again.
    await context.clearCookies();
    const p5 = await context.newPage();
    const r5 = await p5.goto(gui.base + "/");
    check(r5.status() === 403, "page without cookie and token: 403", r5.status());
    await p5.close();

    // 6. The Parameters workspace, on a copy of test_cavity (data/ is never written).
    const exp2 = path.join(tmp, "exp"), out2 = path.join(tmp, "out2"), pdir = path.join(exp2, "parameters");
    for (const sub of ["parameters", "cal", "img"]) fs.cpSync(path.join(repo, "data/test_cavity", sub), path.join(exp2, sub), { recursive: true });
    const gui2 = await startGui(exp2, out2);
    try {
      const pp = await context.newPage();
      const pproblems = [];
      pp.on("pageerror", (e) => pproblems.push("page error: " + e.message));
      pp.on("console", (m) => { if (m.type() === "error" && !/status of 400/.test(m.text())) pproblems.push(`console.${m.type()}: ${m.text()}`); });
      await pp.goto(gui2.url);
      await pp.waitForFunction(() => document.getElementById("exp").textContent.length > 0, null, { timeout: 30000 });
      await pp.click("#tab_params");
      await pp.waitForSelector('[data-id="targ_rec.gvthres.0"]', { timeout: 30000 });
      const files = await pp.$$eval("#pgroups section h2", (h) => h.map((x) => x.textContent));
      check(["ptv.par", "sequence.par", "criteria.par", "targ_rec.par", "track.par", "detect_plate.par", "orient.par",
        "man_ori.par", "man_ori.dat", "cal_ori.par", "dumbbell.par", "shaking.par", "examine.par", "multi_planes.par",
        "sortgrid.par", "unsharp_mask.par", "pft_version.par"].every((f) => files.includes(f)),
      "Parameters: every parameter file has its group", JSON.stringify(files));
      check(!(await pp.isVisible("#viewer")) && await pp.isVisible("#pgroups"), "Parameters tab replaces the viewer");
      const row = await pp.textContent('tr:has([data-id="track.dvxmin"])');
      check(/mm\/frame/.test(row) && /Minimum x displacement/.test(row), "a field shows its meaning and unit", row);
      const p0 = snapshot(pdir);
      // Invalid values: text in a number field, a negative pixel count.
      await pp.fill('[data-id="track.dvxmin"]', "abc");
      await pp.fill('[data-id="targ_rec.nnmin"]', "-3");
      await pp.click("#p_save");
      await pp.waitForFunction(() => document.querySelector('[data-err="track.dvxmin"]').textContent.length > 0, null, { timeout: 30000 });
      const errs = await pp.evaluate(() => ({
        dvxmin: document.querySelector('[data-err="track.dvxmin"]').textContent,
        nnmin: document.querySelector('[data-err="targ_rec.nnmin"]').textContent,
        bad: Array.from(document.querySelectorAll("#pgroups input.bad")).map((e) => e.dataset.id),
        msg: document.getElementById("p_msg").textContent }));
      check(/not a number/.test(errs.dvxmin) && /out of range/.test(errs.nnmin) && errs.bad.length === 2 && /nothing written/.test(errs.msg),
        "invalid values: errors shown at track.dvxmin and targ_rec.nnmin", JSON.stringify(errs));
      check(sameFiles(snapshot(pdir), p0), "invalid values: no parameter file changed");
      await pp.locator('[data-group="targ_rec"]').scrollIntoViewIfNeeded();
      await pp.screenshot({ path: path.join(artifacts, "5-parameters-invalid.png") });
      await pp.locator('[data-group="track"]').screenshot({ path: path.join(artifacts, "6-parameters-invalid-track.png") });
      // A higher grey threshold for camera 1, saved; then the page's Run.
      await pp.click("#p_reload");
      await pp.waitForFunction(() => !document.querySelector("#pgroups input.bad"), null, { timeout: 30000 });
      await pp.fill('[data-id="targ_rec.gvthres.0"]', "40");
      await pp.evaluate(() => { document.getElementById("p_msg").textContent = ""; });
      await pp.click("#p_save");
      await pp.waitForFunction(() => /^saved/.test(document.getElementById("p_msg").textContent), null, { timeout: 30000 });
      const p1 = snapshot(pdir);
      const targLines = p1["targ_rec.par"].split("\n"), targOld = p0["targ_rec.par"].split("\n");
      check(targLines[0] === "40" && sameFiles(targLines.slice(1), targOld.slice(1)), "targ_rec.par: camera 1's threshold is 40, the other lines as before", targLines.join(" "));
      check(p1["targ_rec.par.bck"] === p0["targ_rec.par"], "targ_rec.par.bck holds the old file");
      check(Object.keys(p1).length === Object.keys(p0).length + 1 && Object.keys(p0).every((f) => f === "targ_rec.par" || p1[f] === p0[f]),
        "no other parameter file changed");
      check((await pp.inputValue('[data-id="targ_rec.gvthres.0"]')) === "40", "the saved value is shown after the save");
      await pp.evaluate(() => window.scrollTo(0, 0));
      await pp.screenshot({ path: path.join(artifacts, "4-parameters.png"), fullPage: true });
      await pp.click("#tab_view");
      const run1 = await runOnPage(pp, gui2);
      const base = (cam) => targetCount(path.join(out, `img/cam${cam}.10001_targets`));
      const after1 = (cam) => targetCount(path.join(out2, `img/cam${cam}.10001_targets`));
      check(!run1.error && after1(1) > 0 && after1(1) < base(1), "Run after the save: fewer targets in camera 1 (threshold 40 vs 9)",
        `${after1(1)} vs ${base(1)}; ${JSON.stringify(run1)}`);
      check([2, 3, 4].every((c) => after1(c) === base(c)), "the other cameras' targets as before",
        [2, 3, 4].map((c) => `${after1(c)}/${base(c)}`).join(" "));
      const links = async () => (await api(gui2, "/api/stats")).json.frames.reduce((s, f) => s + (f.links || 0), 0);
      const links1 = await links(), targets1 = after1(1);
      // A narrower x velocity range (track.par), saved; the next Run links fewer particles.
      await pp.click("#tab_params");
      await pp.waitForSelector('[data-id="track.dvxmin"]');
      await pp.fill('[data-id="track.dvxmin"]', "-1");
      await pp.fill('[data-id="track.dvxmax"]', "1");
      // The first save's "saved ..." is still shown: clear it, so the wait below sees
      // this save's answer.
      await pp.evaluate(() => { document.getElementById("p_msg").textContent = ""; });
      await pp.click("#p_save");
      await pp.waitForFunction(() => /^saved/.test(document.getElementById("p_msg").textContent), null, { timeout: 30000 });
      const track = fs.readFileSync(path.join(pdir, "track.par"), "utf8").split("\n");
      check(track[0] === "-1" && track[1] === "1" && sameFiles(track.slice(2), p0["track.par"].split("\n").slice(2)),
        "track.par: dvxmin -1, dvxmax 1, the other lines as before", track.join(" "));
      await pp.click("#tab_view");
      const run2 = await runOnPage(pp, gui2);
      const links2 = await links();
      console.log(`parameters: camera 1 targets (frame 10001) ${base(1)} at threshold 9, ${targets1} at 40; ` +
        `links (all frames) ${links1} with dvx -15.5..15.5, ${links2} with dvx -1..1`);
      check(!run2.error && after1(1) === targets1 && links2 < links1,
        "Run after the track.par save: fewer links with the narrower velocity range", `${links2} vs ${links1} links, camera 1 ${after1(1)} vs ${targets1} targets`);
      check(pproblems.length === 0, "Parameters page: no console errors", JSON.stringify(pproblems));
      await pp.close();
    } finally {
      gui2.proc.kill();
    }
  } catch (e) {
    check(false, "browser test ran to its end", e.stack || e);
  } finally {
    await context.close();
    gui.proc.kill();
    fs.rmSync(tmp, { recursive: true, force: true });
  }
  console.log(`screenshots: ${artifacts}`);
  console.log(`browser: ${passed} passed, ${failed} failed`);
  process.exit(failed === 0 ? 0 : 1);
})().catch((e) => { console.error(e); process.exit(1); });
