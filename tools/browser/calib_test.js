// Real-browser test of the GUI's calibration workspace (crates/openptv-gui/src/index.html,
// routes /api/calib*): headless Chromium (Debian's /usr/bin/chromium) driven by
// playwright-core.
//
//   node tools/browser/calib_test.js OPENPTV_BINARY ARTIFACTS_DIR
//
// On two copies of data/test_cavity in a temporary folder:
//  * the reference: `openptv calibrate REF` from the shipped .ori files (the CLI);
//  * the page: `openptv gui EXP`, where EXP's cal/*.ori are first replaced by a default
//    pose (camera at the origin, no rotation, the shipped interior orientation). For each
//    camera the test clicks the 4 points of man_ori.dat on the displayed calibration image
//    (mouse clicks at those pixel positions, through the page), asks for the initial pose
//    from the clicks, detects, sorts, orients, and saves. The .ori files written must be
//    within 0.05 mm and 1e-4 rad of the reference. On the way: the clicks are saved to
//    man_ori.dat (.bck kept), the initial-guess overlay follows an edit of x0, a detection
//    threshold is tried without writing detect_plate.par, a restore from .bck works.
// Screenshots: ARTIFACTS_DIR/calib-*.png. Exit status 0 when every check passed.
"use strict";
const { chromium } = require("playwright-core");
const { spawn, execFileSync } = require("node:child_process");
const fs = require("node:fs");
const os = require("node:os");
const path = require("node:path");
const readline = require("node:readline");

const [binary, artifacts] = process.argv.slice(2);
if (!binary || !artifacts) {
  console.error("usage: node calib_test.js OPENPTV_BINARY ARTIFACTS_DIR");
  process.exit(2);
}
const repo = path.resolve(__dirname, "../..");
const chromiumPath = process.env.CHROMIUM || "/usr/bin/chromium";
fs.mkdirSync(artifacts, { recursive: true });
const tmp = fs.mkdtempSync(path.join(os.tmpdir(), "openptv-calib-test-"));
// "default": start from default .ori files and the initial pose from the clicks;
// "shipped": start from the shipped .ori files and liboptv's raw orientation.
const START = process.env.OPENPTV_CALIB_START || "default";

let passed = 0, failed = 0;
function check(ok, what, detail) {
  if (ok) { passed++; console.log(`ok: ${what}`); }
  else { failed++; console.log(`FAILED: ${what}${detail === undefined ? "" : ": " + detail}`); }
}

function startGui(exp) {
  const proc = spawn(binary, ["gui", exp, "--port", "0"], { stdio: ["ignore", "pipe", "pipe"] });
  proc.stderr.on("data", (d) => process.stderr.write("[openptv gui] " + d));
  return new Promise((resolve, reject) => {
    const timer = setTimeout(() => reject(new Error("openptv gui printed no address in 60 s")), 60000);
    proc.on("exit", (code) => reject(new Error(`openptv gui exited (${code}) before printing its address`)));
    readline.createInterface({ input: proc.stdout }).once("line", (line) => {
      clearTimeout(timer);
      const m = /^(http:\/\/127\.0\.0\.1:\d+)\/\?token=([0-9a-f]{32,})(\s|$)/.exec(line);
      if (!m) reject(new Error("first line holds no address with a token: " + line));
      else resolve({ proc, url: m[0].trim(), base: m[1], token: m[2] });
    });
  });
}

function copyExperiment(to) {
  for (const sub of ["parameters", "cal", "img"]) fs.cpSync(path.join(repo, "data/test_cavity", sub), path.join(to, sub), { recursive: true });
}

/** An .ori file: position (mm), angles (rad). */
function readOri(file) {
  const v = fs.readFileSync(file, "utf8").trim().split(/\s+/).map(Number);
  return { pos: v.slice(0, 3), ang: v.slice(3, 6), text: fs.readFileSync(file, "utf8") };
}

/** Replaces the exterior orientation of an .ori file by the default pose (origin, no
 * rotation), keeping the interior orientation and the glass vector. */
function defaultOri(file) {
  const lines = fs.readFileSync(file, "utf8").split("\n").filter((l) => l.trim() !== "");
  // Lines: position, angles, 3 rotation rows, xh yh, cc, glass.
  const out = ["0.0 0.0 0.0", "0.0 0.0 0.0", "", "1.0 0.0 0.0", "0.0 1.0 0.0", "0.0 0.0 1.0", "", lines[5], lines[6], "", lines[7], ""];
  fs.writeFileSync(file, out.join("\n"));
}

/** liboptv's rotation matrix Rx(omega) Ry(phi) Rz(kappa). */
function rotation([om, ph, ka]) {
  const [co, so, cp, sp, ck, sk] = [Math.cos(om), Math.sin(om), Math.cos(ph), Math.sin(ph), Math.cos(ka), Math.sin(ka)];
  return [[cp * ck, -cp * sk, sp], [co * sk + so * sp * ck, co * ck - so * sp * sk, -so * cp], [so * sk - co * sp * ck, so * ck + co * sp * sk, co * cp]];
}
/** The angle (rad) of the rotation between two orientations: an angle triple and the
 * same triple shifted by pi (omega + pi, pi - phi, kappa + pi) are the same rotation. */
function rotationAngle(a, b) {
  const A = rotation(a), B = rotation(b);
  let tr = 0;
  for (let i = 0; i < 3; i++) for (let k = 0; k < 3; k++) tr += A[k][i] * B[k][i];
  return Math.acos(Math.min(1, Math.max(-1, (tr - 1) / 2)));
}

const wait = (ms) => new Promise((r) => setTimeout(r, ms));

(async () => {
  const ref = path.join(tmp, "ref"), exp = path.join(tmp, "exp");
  copyExperiment(ref); copyExperiment(exp);
  const cli = execFileSync(binary, ["calibrate", ref], { encoding: "utf8" });
  console.log("reference (openptv calibrate from the shipped .ori):\n" + cli.split("\n").filter((l) => /^cam\d: \d+ points/.test(l)).join("\n"));
  const ncams = 4;
  if (START === "default") for (let c = 1; c <= ncams; c++) defaultOri(path.join(exp, `cal/cam${c}.tif.ori`));
  const manDat = fs.readFileSync(path.join(exp, "parameters/man_ori.dat"), "utf8").trim().split(/\s+/).map(Number);
  const clicksOf = (c) => [0, 1, 2, 3].map((k) => [manDat[8 * c + 2 * k], manDat[8 * c + 2 * k + 1]]);
  const detectPlate = fs.readFileSync(path.join(exp, "parameters/detect_plate.par"), "utf8");

  const gui = await startGui(exp);
  const profile = fs.mkdtempSync(path.join(tmp, "profile-"));
  const context = await chromium.launchPersistentContext(profile, {
    executablePath: chromiumPath, headless: true, viewport: { width: 1700, height: 1100 },
    args: ["--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run", "--disable-background-networking",
      "--disable-component-update", "--disable-sync", "--disable-dev-shm-usage"],
  });
  try {
    const page = await context.newPage();
    const problems = [];
    page.on("pageerror", (e) => problems.push("page error: " + e.message));
    page.on("console", (m) => { if (m.type() === "error") problems.push("console.error: " + m.text()); });
    await page.goto(gui.url);
    await page.waitForFunction(() => document.getElementById("exp").textContent.length > 0, null, { timeout: 30000 });
    await page.click("#tab_calib");
    await page.waitForFunction(() => C.s && C.img[0] && C.guess[0], null, { timeout: 30000 });
    check(await page.isVisible("#c_canvas") && !(await page.isVisible("#viewer")), "Calibration tab shows its workspace");
    const msg = async () => page.textContent("#c_msg");
    /** Clicks a button and waits for the workspace's answer to it. */
    async function press(id, label) {
      await page.evaluate(() => { document.getElementById("c_msg").textContent = ""; });
      await page.click("#" + id);
      await page.waitForFunction((l) => { const t = document.getElementById("c_msg").textContent; return t.length > 0 && !t.endsWith("…"); }, label, { timeout: 60000 });
      const m = await msg(), err = await page.getAttribute("#c_msg", "class");
      if (err === "err") throw new Error(`${id}: ${m}`);
      return m;
    }
    const results = [];
    for (let c = 0; c < ncams; c++) {
      await page.click(`#c_cam${c}`);
      await page.waitForFunction((k) => C.cam === k && C.img[k], c, { timeout: 30000 });
      await page.click("#c_clicks_clear");
      // Click the 4 points of man_ori.dat on the displayed image.
      const box = await page.locator("#c_canvas").boundingBox();
      const [imx, imy] = await page.evaluate(() => [C.s.imx, C.s.imy]);
      for (const [x, y] of clicksOf(c)) {
        await page.mouse.click(box.x + (x + 0.5) * box.width / imx, box.y + (y + 0.5) * box.height / imy);
      }
      const got = await page.evaluate((k) => C.clicks[k], c);
      const off = Math.max(...got.map((p, k) => Math.hypot(p[0] - clicksOf(c)[k][0], p[1] - clicksOf(c)[k][1])));
      check(got.every((p) => p) && off < 1.5, `camera ${c + 1}: 4 clicks at the man_ori.dat points (largest offset ${off.toFixed(2)} px)`, JSON.stringify(got));
      if (c === 0) await page.screenshot({ path: path.join(artifacts, "calib-1-clicks.png"), fullPage: true });
      const before = await page.evaluate((k) => JSON.stringify(C.guess[k]), c);
      await press(START === "default" ? "c_pose" : "c_raw");
      await page.waitForFunction(([k, b]) => JSON.stringify(C.guess[k]) !== b, [c, before], { timeout: 30000 });
      // The initial guess: the body's projections near the clicked points.
      const near = await page.evaluate((k) => {
        const cam = C.s.cameras[k];
        return cam.man_rows.map((row, i) => { const p = C.guess[k][row - 1]; return Math.hypot(p[1] - C.clicks[k][i][0], p[2] - C.clicks[k][i][1]); });
      }, c);
      check(Math.max(...near) < 5, `camera ${c + 1}: the initial guess puts the 4 body points on the clicks (${near.map((d) => d.toFixed(2)).join(", ")} px)`);
      if (c === 0) {
        await page.screenshot({ path: path.join(artifacts, "calib-2-initial-guess.png"), fullPage: true });
        // A live edit of x0 moves the overlay; back to the value.
        const x0 = +(await page.inputValue("#ce_x0")), g0 = await page.evaluate(() => JSON.stringify(C.guess[0]));
        await page.fill("#ce_x0", String(x0 + 15));
        await page.waitForFunction((b) => JSON.stringify(C.guess[0]) !== b, g0, { timeout: 30000 });
        const shift = await page.evaluate((b) => { const o = JSON.parse(b); return Math.hypot(C.guess[0][10][1] - o[10][1], C.guess[0][10][2] - o[10][2]); }, g0);
        check(shift > 2, `x0 + 15 mm moves the initial guess live (${shift.toFixed(1)} px)`);
        await page.screenshot({ path: path.join(artifacts, "calib-3-edited-x0.png"), fullPage: true });
        await page.fill("#ce_x0", String(x0));
        await page.waitForFunction((b) => JSON.stringify(C.guess[0]) === b, g0, { timeout: 30000 });
        // A threshold tried live: fewer detections, detect_plate.par unchanged.
        await page.fill("#cd_gvthres", "150");
        const fewer = await press("c_detect");
        await page.fill("#cd_gvthres", await page.evaluate(() => String(C.s.cameras[0].detect_plate.gvthres)));
        const normal = await press("c_detect");
        const [nf, nn] = [fewer, normal].map((m) => parseInt(/(\d+) targets/.exec(m)[1], 10));
        check(nf < nn && fs.readFileSync(path.join(exp, "parameters/detect_plate.par"), "utf8") === detectPlate,
          `threshold 150 tried live: ${nf} targets vs ${nn}, detect_plate.par unchanged`);
        // "Save values": detect_plate.par gets camera 1's threshold (old file as .bck);
        // then back to the shipped value.
        const g0v = await page.inputValue("#cd_gvthres");
        await page.fill("#cd_gvthres", String(+g0v + 1));
        await press("c_detect_save");
        const dp = fs.readFileSync(path.join(exp, "parameters/detect_plate.par"), "utf8").trim().split(/\s+/);
        check(+dp[0] === +g0v + 1 && fs.readFileSync(path.join(exp, "parameters/detect_plate.par.bck"), "utf8") === detectPlate,
          `Save values: detect_plate.par holds camera 1's threshold ${+g0v + 1}, the old file kept as .bck`, dp.join(" "));
        await page.fill("#cd_gvthres", g0v);
        await press("c_detect_save");
        check(+fs.readFileSync(path.join(exp, "parameters/detect_plate.par"), "utf8").trim().split(/\s+/)[0] === +g0v, "threshold saved back");
        await press("c_detect");
      } else {
        await press("c_detect");
      }
      const sorted = await press("c_sort");
      const nmatch = await page.evaluate((k) => C.match[k].length, c);
      check(nmatch > 30, `camera ${c + 1}: sortgrid matched ${nmatch} body points`, sorted);
      if (c === 0) await page.screenshot({ path: path.join(artifacts, "calib-4-sortgrid.png"), fullPage: true });
      // With a default start a first orientation moves the pose by more than the sortgrid
      // radius can follow in one step: sort and orient again from the refined pose, as a
      // user does, until the matches no longer change.
      let last = -1, r;
      for (let round = 0; round < 4; round++) {
        await press("c_orient");
        r = await page.evaluate((k) => C.res[k], c);
        if (r.used === last) break;
        last = r.used;
        await press("c_sort");
      }
      check(r.rms_px < 3, `camera ${c + 1}: orientation, ${r.used} points, RMS ${r.rms_px.toFixed(3)} px`);
      results.push(r);
      if (c === 0) await page.screenshot({ path: path.join(artifacts, "calib-5-orientation.png"), fullPage: true });
      await press("c_save");
    }
    // The clicks to man_ori.dat (old kept as .bck).
    const dat0 = fs.readFileSync(path.join(exp, "parameters/man_ori.dat"), "utf8");
    await press("c_clicks_save");
    const dat1 = fs.readFileSync(path.join(exp, "parameters/man_ori.dat"), "utf8").trim().split(/\s+/).map(Number);
    check(fs.readFileSync(path.join(exp, "parameters/man_ori.dat.bck"), "utf8") === dat0 && dat1.length === 32 &&
      dat1.every((v, i) => Math.abs(v - manDat[i]) < 1.5), "Save clicks: man_ori.dat holds the clicks, man_ori.dat.bck the old file");
    // The .ori files against the CLI's.
    let worstPos = 0, worstAng = 0;
    for (let c = 1; c <= ncams; c++) {
      const a = readOri(path.join(exp, `cal/cam${c}.tif.ori`)), b = readOri(path.join(ref, `cal/cam${c}.tif.ori`));
      const dp = Math.max(...a.pos.map((v, i) => Math.abs(v - b.pos[i])));
      // The rotations compared (the angle triples may differ by 2 pi, or by the pi shift
      // that gives the same rotation).
      const da = rotationAngle(a.ang, b.ang);
      console.log(`cam${c}: page vs CLI: position ${dp.toExponential(2)} mm, angles ${da.toExponential(2)} rad; RMS ${results[c - 1].rms_px.toFixed(3)} px`);
      worstPos = Math.max(worstPos, dp); worstAng = Math.max(worstAng, da);
      check(fs.existsSync(path.join(exp, `cal/cam${c}.tif.ori.bck`)), `cam${c}: the old .ori kept as .bck`);
    }
    check(worstPos < 0.05 && worstAng < 1e-4, `the page's .ori files within 0.05 mm and 1e-4 rad of openptv calibrate's (worst ${worstPos.toExponential(2)} mm, ${worstAng.toExponential(2)} rad)`);
    // Restore camera 4 from .bck: the file before the save comes back.
    const bck = fs.readFileSync(path.join(exp, "cal/cam4.tif.ori.bck"), "utf8");
    await press("c_restore");
    check(fs.readFileSync(path.join(exp, "cal/cam4.tif.ori"), "utf8") === bck, "Restore from .bck puts camera 4's old .ori back");
    await page.screenshot({ path: path.join(artifacts, "calib-6-saved.png"), fullPage: true });
    check(problems.length === 0, "calibration workspace: no page errors", JSON.stringify(problems));
  } catch (e) {
    check(false, "calibration browser test ran to its end", e.stack || e);
  } finally {
    await context.close();
    gui.proc.kill();
    fs.rmSync(tmp, { recursive: true, force: true });
  }
  console.log(`screenshots: ${artifacts}/calib-*.png`);
  console.log(`calibration browser test: ${passed} passed, ${failed} failed`);
  process.exit(failed === 0 ? 0 : 1);
})().catch((e) => { console.error(e); process.exit(1); });
