// The viewer's camera: the mouse and the API move it alike and the hash follows; touch rotates,
// pinches and pans.
import { noProblems } from './harness.mjs';
import { WAIT, daemon, ids, openViewer, grab, differing, close, viewerSuite } from './viewer_util.mjs';

const tests = {
  async 'the mouse and the API move the camera alike, and the hash follows'({ browser, checks }) {
    const { page, watched, context } = await openViewer({ browser }, ids.vase);
    const start = await page.evaluate(() => window.vitrine.viewer.getCamera());
    const img0 = await grab(page);
    const box = await page.locator('#view').boundingBox();
    const cx = box.x + box.width / 2, cy = box.y + box.height / 2;
    await page.mouse.move(cx, cy);
    await page.mouse.down();
    await page.mouse.move(cx + 80, cy, { steps: 8 });
    await page.mouse.up();
    const dragged = await page.evaluate(() => window.vitrine.viewer.getCamera());
    const viaApi = await page.evaluate((s) => {
      const v = window.vitrine.viewer;
      v.setCamera(s);
      v.rotate(0, 80 * 0.5, 0, { relative: true });
      return v.getCamera();
    }, start);
    checks.check('left drag of 80 px = rotate(0, 40, 0, {relative: true})',
      close(dragged.rotation, viaApi.rotation, 1e-5) && !close(dragged.rotation, start.rotation),
      { start: start.rotation, dragged: dragged.rotation, viaApi: viaApi.rotation });
    const img1 = await grab(page);
    checks.check('the drag changed the image', differing(img0, img1) > 1000, differing(img0, img1));
    await page.waitForFunction((r) => location.hash.includes(`r=${r}`),
      viaApi.rotation.map((v) => +v.toPrecision(6)).join(','), { timeout: 5000 }).catch(() => {});
    const hash = await page.evaluate(() => location.hash);
    checks.check('the hash holds the camera', hash.startsWith('#r=') && hash.includes('&t='), hash);

    // A trackball: after turning 90 degrees about X, a horizontal drag still turns about the
    // screen's vertical axis.
    const turned = await page.evaluate(() => {
      const v = window.vitrine.viewer;
      v.rotate(90, 0, 0);
      return v.getCamera();
    });
    await page.mouse.move(cx, cy);
    await page.mouse.down();
    await page.mouse.move(cx + 60, cy, { steps: 6 });
    await page.mouse.up();
    const after = await page.evaluate(() => window.vitrine.viewer.getCamera());
    const expect = await page.evaluate((s) => {
      const v = window.vitrine.viewer;
      v.setCamera(s);
      v.rotate(0, 30, 0, { relative: true }); // about the view's Y axis, whatever came before
      return v.getCamera();
    }, turned);
    checks.check('after 90 degrees about X a horizontal drag still turns about the view Y axis',
      close(after.rotation, expect.rotation, 1e-5), { after: after.rotation, expect: expect.rotation });

    // Right drag pans: the same as translating by the pixels' size at the pivot's depth.
    const before = await page.evaluate(() => window.vitrine.viewer.getCamera());
    await page.mouse.move(cx, cy);
    await page.mouse.down({ button: 'right' });
    await page.mouse.move(cx + 50, cy - 20, { steps: 5 });
    await page.mouse.up({ button: 'right' });
    const panned = await page.evaluate(() => window.vitrine.viewer.getCamera());
    const pannedApi = await page.evaluate((s) => {
      const v = window.vitrine.viewer;
      v.setCamera(s);
      v.pan(50, -20);
      return v.getCamera();
    }, before);
    checks.check('right drag pans like viewer.pan (translation x up, y up, z kept)',
      close(panned.translation, pannedApi.translation, 1e-5) &&
      panned.translation[0] > before.translation[0] && panned.translation[1] > before.translation[1] &&
      Math.abs(panned.translation[2] - before.translation[2]) < 1e-9,
    { before: before.translation, panned: panned.translation, api: pannedApi.translation });

    // The wheel zooms toward the cursor: nearer, and the point under the cursor stays put.
    const z0 = await page.evaluate(() => window.vitrine.viewer.getCamera().translation);
    await page.mouse.move(cx, cy);
    await page.mouse.wheel(0, -300);
    await page.waitForFunction((t) => window.vitrine.viewer.getCamera().translation[2] !== t[2], z0,
      { timeout: 5000 }).catch(() => {});
    const z1 = await page.evaluate(() => window.vitrine.viewer.getCamera().translation);
    checks.check(`the wheel zooms in toward the cursor (distance ${(-z0[2]).toFixed(3)} -> ` +
      `${(-z1[2]).toFixed(3)}, centred so x and y stay)`, -z1[2] < -z0[2] &&
      Math.abs(z1[0] - z0[0]) < 1e-3 * Math.abs(z0[2]) + 1e-3, { z0, z1 });

    // A shared view: opening the page with this hash gives the same camera.
    const cam = await page.evaluate(() => window.vitrine.viewer.getCamera());
    await page.waitForTimeout(300);
    const shared = await page.evaluate(() => location.hash);
    const second = await openViewer({ browser }, ids.vase, { hash: shared });
    const cam2 = await second.page.evaluate(() => window.vitrine.viewer.getCamera());
    checks.check('a page opened with the hash shows the same camera',
      close(cam.rotation, cam2.rotation, 1e-4) && close(cam.translation, cam2.translation, 1e-3),
      { cam, cam2 });
    await second.context.close();
    noProblems(checks, 'camera', watched);
    await context.close();
  },

  async 'touch: one finger rotates, two pinch and pan'({ browser, checks }) {
    const context = await browser.newContext({ viewport: { width: 640, height: 480 }, hasTouch: true });
    const page = await context.newPage();
    await page.goto(daemon.url(`/view/${ids.vase}`));
    await page.waitForFunction(() => document.body.dataset.state === 'ready', null, WAIT);
    const cdp = await context.newCDPSession(page);
    const box = await page.locator('#view').boundingBox();
    const cx = box.x + box.width / 2, cy = box.y + box.height / 2;
    const touch = (type, points) => cdp.send('Input.dispatchTouchEvent', {
      type, touchPoints: points.map(([x, y], id) => ({ x, y, id })) });
    const cam = () => page.evaluate(() => window.vitrine.viewer.getCamera());
    const start = await cam();
    await touch('touchStart', [[cx, cy]]);
    for (let i = 1; i <= 6; i++) await touch('touchMove', [[cx + i * 10, cy]]);
    await touch('touchEnd', []);
    const rotated = await cam();
    const expect = await page.evaluate((s) => {
      const v = window.vitrine.viewer;
      v.setCamera(s);
      v.rotate(0, 60 * 0.5, 0, { relative: true });
      return v.getCamera();
    }, start);
    checks.check('one finger moved 60 px rotates like a 60 px drag', close(rotated.rotation,
      expect.rotation, 1e-5), { rotated: rotated.rotation, expect: expect.rotation });
    // Two fingers spreading apart zoom in; moving together they pan.
    const before = await cam();
    await touch('touchStart', [[cx - 40, cy], [cx + 40, cy]]);
    for (let i = 1; i <= 5; i++) await touch('touchMove', [[cx - 40 - i * 12, cy], [cx + 40 + i * 12, cy]]);
    await touch('touchEnd', []);
    const pinched = await cam();
    checks.check(`spreading two fingers zooms in (distance ${(-before.translation[2]).toFixed(3)} ` +
      `-> ${(-pinched.translation[2]).toFixed(3)}), without turning`,
    -pinched.translation[2] < -before.translation[2] * 0.9 &&
      close(pinched.rotation, before.rotation, 1e-9), { before, pinched });
    await touch('touchStart', [[cx - 40, cy], [cx + 40, cy]]);
    for (let i = 1; i <= 5; i++) await touch('touchMove', [[cx - 40 + i * 10, cy + i * 6], [cx + 40 + i * 10, cy + i * 6]]);
    await touch('touchEnd', []);
    const panned = await cam();
    checks.check('two fingers moving together pan right and down, without turning',
      panned.translation[0] > pinched.translation[0] && panned.translation[1] < pinched.translation[1] &&
      close(panned.rotation, pinched.rotation, 1e-9), { pinched: pinched.translation, panned: panned.translation });
    await context.close();
  },
};

await viewerSuite(tests, ['vase']);
