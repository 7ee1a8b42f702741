// The operator page in a real browser (Playwright's playwright-core driving Debian's chromium,
// headless): a simulated ball reaching PASSED is shown with its states, coverage and images (the
// trajectory plot, from the motion service, among them); an IN_DOUBT job is shown, the resolve
// action is refused for a token without the operator role (the job service's PERMISSION_DENIED,
// shown in words) and accepted for the operator, whose name then stands in the job's events and
// in the audit view (with the MES's refused try), which filters by job and time; a POST without
// the CSRF token is refused; saving a recipe without the admin role is refused, shown and
// audited; the admin creates a recipe and edits it, both audited with their values; MES may not
// see the audit trail. Screenshots (1280 × 800) go to OUT_DIR.
//
//   node hmi_browser_test.mjs FIXTURE WORKDIR CA SERVER.pem SERVER.key INKCELL-HMI OUT_DIR
import { spawn } from 'node:child_process';
import { createInterface } from 'node:readline';
import { mkdirSync, readFileSync } from 'node:fs';
import { chromium } from 'playwright-core';

const [fixture, workdir, ca, cert, key, hmi, outDir] = process.argv.slice(2);
mkdirSync(outDir, { recursive: true });
const t0 = Date.now();
const log = (m) => console.log(`[${((Date.now() - t0) / 1000).toFixed(1)} s] ${m}`);
let failures = 0;
const check = (ok, what) => { console.log(`${ok ? 'ok  ' : 'FAIL'} ${what}`); if (!ok) failures++; };

const child = spawn(fixture, [workdir, ca, cert, key, hmi], { stdio: ['pipe', 'pipe', 'inherit'] });
const cell = await new Promise((resolve, reject) => {
  const rl = createInterface({ input: child.stdout });
  rl.once('line', (l) => resolve(JSON.parse(l)));
  child.once('exit', (c) => reject(new Error(`fixture exited ${c} before it was ready`)));
});
log(`cell up, page at ${cell.url}`);

const browser = await chromium.launch({ executablePath: '/usr/bin/chromium', args: ['--no-sandbox'] });
try {
  const context = await browser.newContext({ ignoreHTTPSErrors: true, viewport: { width: 1280, height: 800 } });
  const page = await context.newPage();
  const shot = (name) => page.screenshot({ path: `${outDir}/${name}.png` });

  async function login(token) {
    await page.goto(cell.url);
    await page.locator('#login-token').fill(token);
    await page.locator('#login-button').click();
    await page.locator('#app').waitFor({ state: 'visible' });
  }
  // Until the server has ended the session (a navigation before it would keep it).
  async function logout() {
    await page.locator('#logout-button').click();
    await page.locator('#login-token').waitFor({ state: 'visible' });
  }
  const row = (ball) => page.locator(`#jobs tbody tr[data-ball="${ball}"]`);

  // Without a session the API refuses and the page asks for a token.
  await page.goto(cell.url);
  await page.locator('#login-token').waitFor({ state: 'visible' });
  const anon = await page.evaluate(async () => (await fetch('/api/cell')).status);
  check(anon === 401, `GET /api/cell without a session is 401 (got ${anon})`);
  await page.locator('#login-token').fill('not-a-token-' + 'x'.repeat(40));
  await page.locator('#login-button').click();
  await page.locator('#who').filter({ hasText: 'login refused' }).waitFor();
  check(true, 'an unknown token is refused at login');

  // The MES token (no operator role): sees the cell.
  await login(cell.mes_token);
  await row(cell.doubt_ball).waitFor();
  await shot('01-cell-running');
  // The IN_DOUBT job; the MES token may not resolve it.
  await row(cell.doubt_ball).click();
  await page.locator('#detail-state').filter({ hasText: 'IN_DOUBT' }).waitFor();
  const why = await page.locator('#detail-reason').textContent();
  check(/an operator must/.test(why), `the reason in words: ${why}`);
  await page.locator('#resolve-inked').selectOption('not-inked');
  await page.locator('#resolve-note').fill('checked by hand: no ink');
  await page.locator('#btn-resolve').click();
  await page.locator('#confirm').waitFor({ state: 'visible' });
  await page.locator('#btn-confirm').click();
  await page.locator('#error').filter({ hasText: 'PERMISSION_DENIED' }).waitFor();
  check(true, `refused without the operator role: ${await page.locator('#error').textContent()}`);
  await shot('03-resolve-refused-for-mes');
  check((await page.locator('#detail-state').textContent()) === 'IN_DOUBT', 'the job stays IN_DOUBT');
  // MES may not read the audit trail: the page says so instead of showing it.
  await page.locator('#audit-error').filter({ hasText: 'PERMISSION_DENIED' }).waitFor();
  check(true, 'the audit trail is not shown to the MES role');

  // A POST without the CSRF token is refused, whoever sends it.
  const csrf = await page.evaluate(async (id) => (await fetch('/api/resolve', {
    method: 'POST', headers: { 'Content-Type': 'application/json' },
    body: JSON.stringify({ job_id: id, inked: false }) })).status,
    await page.locator('#detail-id').textContent());
  check(csrf === 403, `POST /api/resolve without X-CSRF-Token is 403 (got ${csrf})`);

  // The operator resolves it, after confirming.
  await logout();
  await login(cell.operator_token);
  await row(cell.doubt_ball).click();
  await page.locator('#detail-state').filter({ hasText: 'IN_DOUBT' }).waitFor();
  await page.locator('#resolve-inked').selectOption('not-inked');
  await page.locator('#resolve-note').fill('checked by hand: no ink');
  await page.locator('#btn-resolve').click();
  await page.locator('#confirm').waitFor({ state: 'visible' });
  await shot('04-resolve-confirm');
  await page.locator('#btn-confirm').click();
  await page.locator('#message').filter({ hasText: 'is now FAILED' }).waitFor();
  await page.locator('#detail-state').filter({ hasText: 'FAILED' }).waitFor();
  const last = await page.locator('#events tbody tr').last().locator('td').nth(3).textContent();
  check(/not inked .* by shift-lead \(operator\) from .*via inkcell-hmi from 127\.0\.0\.1: checked by hand: no ink/.test(last),
        `the audit trail names who, from where and why: ${last}`);
  await shot('05-resolved-by-operator');

  // The audit view: the operator's resolve, and the MES's refused one, with who and the result.
  const auditRow = (method, code) => page.locator('#audit tbody tr')
    .filter({ has: page.locator('td:nth-child(4)', { hasText: new RegExp(`^${method}$`) }) })
    .filter({ has: page.locator('td:nth-child(6)', { hasText: new RegExp(`^${code}$`) }) });
  await auditRow('ResolveInDoubt', 'OK').first().waitFor();
  const resolved = await auditRow('ResolveInDoubt', 'OK').first().locator('td').allTextContents();
  check(resolved[1] === 'shift-lead (operator)' && /IN_DOUBT → FAILED: the ball was not inked/.test(resolved[6]),
        `the audit view shows the operator's resolve: ${resolved.join(' | ')}`);
  const refusedRow = await auditRow('ResolveInDoubt', 'PERMISSION_DENIED').first().locator('td').allTextContents();
  check(refusedRow[1] === 'mes-line-1 (mes)' && refusedRow[4] !== '–',
        `... and the MES's refused one, with its job: ${refusedRow.join(' | ')}`);

  // Recipes: the operator sees them; saving one needs the admin role, and the refusal is shown
  // and recorded.
  await page.locator('#recipes tbody tr[data-recipe="size5"]').waitFor();
  await page.locator('#recipe-base').selectOption('size5');
  await page.locator('#recipe-name').fill('size5-slow');
  await page.locator('#recipe-ink_speed_mm_s').fill('60');
  await page.locator('#btn-save-recipe').click();
  await page.locator('#recipe-confirm').waitFor({ state: 'visible' });
  await page.locator('#btn-recipe-confirm').click();
  await page.locator('#recipe-error').filter({ hasText: 'PERMISSION_DENIED' }).waitFor();
  check(true, `saving a recipe without the admin role is refused: ${await page.locator('#recipe-error').textContent()}`);
  check(await page.locator('#recipes tbody tr[data-recipe="size5-slow"]').count() === 0, 'no recipe was stored');
  await auditRow('CreateRecipe', 'PERMISSION_DENIED').first().waitFor({ timeout: 10_000 });
  check(true, 'the refused recipe change is in the audit view');
  await shot('06-audit-and-recipe-refused');

  // The audit view of the selected (resolved) job alone, then of the last 10 minutes.
  const doubtId = await page.locator('#detail-id').textContent();
  const auditTargets = () => page.locator('#audit tbody tr td:nth-child(5)').allTextContents();
  await page.locator('#btn-audit-selected').click();
  await page.waitForFunction((id) => {
    const cells = [...document.querySelectorAll('#audit tbody tr td:nth-child(5)')];
    return cells.length > 0 && cells.every((c) => c.textContent === id);
  }, doubtId);
  const ofJob = await page.locator('#audit tbody tr td:nth-child(4)').allTextContents();
  check(ofJob.includes('ResolveInDoubt') && !ofJob.includes('CreateRecipe'),
        `the audit view of job ${doubtId} alone: ${ofJob.join(', ')}`);
  await page.locator('#audit-target').fill('');
  await page.locator('#audit-window').selectOption('10');
  await page.waitForFunction(() =>
    [...document.querySelectorAll('#audit tbody tr td:nth-child(4)')].some((c) => c.textContent === 'CreateRecipe'));
  check(new Set(await auditTargets()).size > 1, 'the last 10 minutes: every job and recipe again');

  // The admin creates a recipe from a built-in one, then edits it (its next version); both are
  // confirmed first and stand in the audit trail with their values.
  await logout();
  await login(cell.admin_token);
  await page.locator('#recipes tbody tr[data-recipe="size5"]').waitFor();
  await page.locator('#recipe-base').selectOption('size5');
  check(await page.locator('#recipe-name').inputValue() === '', 'a built-in recipe is a start for a new name');
  await page.locator('#recipe-name').fill('size5-slow');
  await page.locator('#recipe-ink_speed_mm_s').fill('60');
  await page.locator('#btn-save-recipe').click();
  await page.locator('#recipe-confirm-text').filter({ hasText: 'Create recipe size5-slow' }).waitFor();
  await page.locator('#btn-recipe-confirm').click();
  await page.locator('#recipe-message').filter({ hasText: 'Saved: size5-slow version 1' }).waitFor();
  await page.locator('#recipes tbody tr[data-recipe="size5-slow"]').waitFor();
  await page.locator('#recipe-base').selectOption('size5-slow');
  const editing = [await page.locator('#recipe-name').inputValue(), await page.locator('#recipe-ink_speed_mm_s').inputValue()];
  check(editing[0] === 'size5-slow' && editing[1] === '60', `the stored recipe in the form to edit: ${editing.join(', ')} mm/s`);
  await page.locator('#recipe-ink_speed_mm_s').fill('80');
  await page.locator('#btn-save-recipe').click();
  await page.locator('#recipe-confirm-text').filter({ hasText: 'Replace recipe size5-slow version 1 with version 2' }).waitFor();
  await page.locator('#btn-recipe-confirm').click();
  await page.locator('#recipe-message').filter({ hasText: 'Saved: size5-slow version 2' }).waitFor();
  const slow = await page.locator('#recipes tbody tr[data-recipe="size5-slow"] td').allTextContents();
  check(slow[1] === '2' && slow[5] === '80', `the edited recipe's row: ${slow.join(' | ')}`);
  await auditRow('CreateRecipe', 'OK').nth(1).waitFor();
  const saves = await auditRow('CreateRecipe', 'OK').evaluateAll((rows) => rows.map((r) => r.cells[6].textContent));
  const admin = await auditRow('CreateRecipe', 'OK').first().locator('td').nth(1).textContent();
  check(admin === 'recipe-admin (admin)' && /ink speed 80 mm\/s/.test(saves[0]) && /ink speed 60 mm\/s/.test(saves[1]),
        `the admin's two saves in the audit view: ${saves.join(' / ')}`);
  await shot('08-recipe-edited-by-admin');

  // Meanwhile the ball went through the cell (seen with the admin's session).
  // Until the ball rests; anything but PASSED fails the test with the job's reason.
  await row(cell.ball).locator('td.state-PASSED, td.state-FAILED, td.state-REJECTED').waitFor({ timeout: 90_000 });
  const rested = await row(cell.ball).locator('td').nth(1).textContent();
  if (rested !== 'PASSED') {
    throw new Error(`${cell.ball} ended ${rested}: ${await row(cell.ball).locator('td').nth(5).textContent()}`);
  }
  log(`${cell.ball} PASSED on the page`);
  await row(cell.ball).click();
  await page.locator('#detail-state').filter({ hasText: 'PASSED' }).waitFor();
  await page.locator('#events tbody tr').nth(6).waitFor();
  const states = await page.locator('#events tbody tr td:nth-child(3)').allTextContents();
  check(JSON.stringify(states) === JSON.stringify(['REGISTERED', 'SCANNED', 'PLANNED', 'EXECUTING', 'EXECUTED', 'INSPECTED', 'PASSED']),
        `the passed ball's states in order: ${states.join(' → ')}`);
  const coverage = await page.locator('#detail-coverage').textContent();
  check(/%.*recipe: at least/.test(coverage), `coverage against the recipe: ${coverage}`);
  const robot = await page.locator('#detail-robot').textContent();
  check(/^\d+\.\d s: inking \d+\.\d s, overhead \d+\.\d s \(park moves \d+\.\d s\)$/.test(robot),
        `the robot's time split into inking and overhead: ${robot}`);
  // An image once the browser has loaded (or failed to load) it.
  const loaded = async (sel) => {
    await page.locator(sel).waitFor({ state: 'visible' });
    return page.locator(sel).evaluate((img) => new Promise((resolve) => {
      const size = () => resolve({ ok: img.complete && img.naturalWidth > 0, w: img.naturalWidth, h: img.naturalHeight });
      if (img.complete) size(); else { img.addEventListener('load', size); img.addEventListener('error', size); }
    }));
  };
  const overlay = await loaded('#overlay img');
  check(overlay.ok, `the inspection overlay image is shown (${overlay.w} × ${overlay.h})`);
  // The trajectory plot: drawn by the motion service from the trajectory the job executed.
  const plot = await loaded('#trajectory img');
  check(plot.ok && plot.w === 1600 && plot.h === 1000, `the trajectory plot is shown (${plot.w} × ${plot.h})`);
  const previewShown = await page.locator('#preview').isVisible();
  console.log(`     plan preview ${previewShown ? 'shown' : 'not in the job record'}`);
  await shot('02-ball-passed');
  await page.locator('#trajectory').scrollIntoViewIfNeeded();
  await shot('07-ball-passed-images');

  // inkcell-hmi's log: one line in words per action, the ball first, refusals too.
  const hmiLog = readFileSync(`${cell.logs}/inkcell-hmi.log`, 'utf8').split('\n');
  const resolvedLine = hmiLog.find((l) => / info  ball doubt-ball-1, job J-[0-9a-f]+: resolved on the page as not inked, now FAILED: from 127\.0\.0\.1 \[inkcell-hmi ResolveInDoubt OK\]$/.test(l));
  check(resolvedLine !== undefined, `inkcell-hmi logs the resolve in words: ${resolvedLine}`);
  const refusedLine = hmiLog.find((l) => / warning job J-[0-9a-f]+: resolve refused: from 127\.0\.0\.1: role 'mes' .*\[inkcell-hmi ResolveInDoubt PERMISSION_DENIED\]$/.test(l));
  check(refusedLine !== undefined, `... and the MES's refused one: ${refusedLine}`);
  check(hmiLog.some((l) => /recipe size5-slow saved as version 2/.test(l)) &&
        hmiLog.some((l) => /request refused: from 127\.0\.0\.1: missing or wrong CSRF token \[inkcell-hmi \/api\/resolve PERMISSION_DENIED\]$/.test(l)),
        'the recipe saves and the CSRF refusal are logged');
  check(!hmiLog.some((l) => l.includes(cell.operator_token) || l.includes(cell.admin_token)), 'no token in the log');
} finally {
  await browser.close();
  child.stdin.end();
  await new Promise((r) => child.once('exit', r));
}
log(`${failures === 0 ? 'passed' : `${failures} check(s) failed`}; screenshots in ${outDir}`);
process.exit(failures === 0 ? 0 : 1);
