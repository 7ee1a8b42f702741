#include "services/hmi/page.h"

namespace inkcell::hmi {

absl::string_view PageHtml() {
  return R"html(<!doctype html>
<html lang="en">
<head>
<meta charset="utf-8">
<meta name="viewport" content="width=1280">
<title>inkcell – cell</title>
<link rel="stylesheet" href="/app.css">
<script src="/app.js" defer></script>
</head>
<body>
<header>
  <h1>inkcell cell</h1>
  <span id="who"></span>
  <button id="logout-button" hidden>Log out</button>
</header>
<main>
  <section id="login" hidden>
    <h2>Log in</h2>
    <p>Your bearer token (the same as for the cell's API; your role decides what you may do).</p>
    <input id="login-token" type="password" autocomplete="off" size="70" aria-label="token">
    <button id="login-button">Log in</button>
  </section>
  <div id="app" hidden>
    <section id="now">
      <h2>Now</h2>
      <div class="row"><span class="label">Ball</span><span id="current-ball">–</span>
        <span class="label">State</span><span id="current-state">idle</span></div>
      <div class="row"><span class="label">Bus</span><span id="bus">–</span></div>
    </section>
    <section id="queue-section">
      <h2>Queue</h2>
      <table id="queue"><thead><tr><th>Ball</th><th>Job</th><th>Since</th></tr></thead>
        <tbody></tbody></table>
    </section>
    <section id="jobs-section">
      <h2>Jobs</h2>
      <table id="jobs"><thead><tr><th>Ball</th><th>State</th><th>Updated</th><th>Coverage</th>
        <th>Overflow</th><th>Reason</th></tr></thead><tbody></tbody></table>
    </section>
    <section id="audit-section">
      <h2>Audit trail <span class="hint">the newest 50 calls that change the cell, refused ones too</span></h2>
      <div id="audit-filter">
        <label>Job / recipe <input id="audit-target" size="20" maxlength="64" placeholder="all"></label>
        <button id="btn-audit-selected">The selected job</button>
        <label>When <select id="audit-window"><option value="">any time</option>
          <option value="10">last 10 minutes</option><option value="60">last hour</option>
          <option value="1440">last 24 hours</option></select></label>
      </div>
      <div id="audit-error" role="alert"></div>
      <table id="audit"><thead><tr><th>Time</th><th>Who</th><th>From</th><th>Call</th>
        <th>Job / recipe</th><th>Result</th><th>Message</th></tr></thead><tbody></tbody></table>
    </section>
    <section id="recipes-section">
      <h2>Recipes <span class="hint">saving one needs the admin role</span></h2>
      <table id="recipes"><thead><tr><th>Name</th><th>Version</th><th>Radius, mm</th>
        <th>Groove w × d, mm</th><th>Pen, mm</th><th>Ink speed, mm/s</th><th>Coverage ≥</th>
        <th>Overflow ≤</th><th>Plan coverage ≥</th></tr></thead><tbody></tbody></table>
      <div id="recipe-form">
        <label>Start from <select id="recipe-base"></select></label>
        <label>Name <input id="recipe-name" size="18" maxlength="64"></label>
        <span id="recipe-fields"></span>
        <button id="btn-save-recipe">Save recipe…</button>
      </div>
      <div id="recipe-confirm" hidden><span id="recipe-confirm-text"></span>
        <button id="btn-recipe-confirm">Confirm</button><button id="btn-recipe-back">Back</button></div>
      <div id="recipe-message" role="status"></div>
      <div id="recipe-error" role="alert"></div>
    </section>
    <section id="detail" hidden>
      <h2>Job <span id="detail-id"></span> – ball <span id="detail-ball"></span></h2>
      <div class="row"><span class="label">State</span><span id="detail-state"></span></div>
      <div class="row"><span class="label">Why</span><span id="detail-reason"></span></div>
      <div class="row"><span class="label">Coverage</span><span id="detail-coverage"></span>
        <span class="label">Overflow</span><span id="detail-overflow"></span></div>
      <div class="row"><span class="label">At the robot</span><span id="detail-robot"></span></div>
      <div id="actions">
        <div id="cancel-action" hidden><button id="btn-cancel-job">Cancel this queued job…</button></div>
        <div id="resolve-action" hidden>
          <label>The ball was <select id="resolve-inked">
            <option value="">choose…</option><option value="inked">inked</option>
            <option value="not-inked">not inked</option></select></label>
          <label>Comment <input id="resolve-note" size="40" maxlength="200"></label>
          <button id="btn-resolve">Resolve…</button>
        </div>
        <div id="confirm" hidden><span id="confirm-text"></span>
          <button id="btn-confirm">Confirm</button><button id="btn-back">Back</button></div>
      </div>
      <div id="message" role="status"></div>
      <div id="error" role="alert"></div>
      <h3>States</h3>
      <table id="events"><thead><tr><th>Time</th><th>From</th><th>To</th><th>Reason</th></tr>
        </thead><tbody></tbody></table>
      <div class="images">
        <figure id="preview" hidden><img alt="plan preview"><figcaption>Plan preview</figcaption></figure>
        <figure id="overlay" hidden><img alt="inspection overlay"><figcaption>Inspection overlay</figcaption></figure>
        <figure id="trajectory" hidden><img alt="trajectory plot"><figcaption>Trajectory: joints over time</figcaption></figure>
      </div>
    </section>
  </div>
</main>
</body>
</html>
)html";
}

absl::string_view PageCss() {
  return R"css(body { font: 15px/1.35 system-ui, sans-serif; margin: 0; color: #1b1f23; background: #f4f5f7; }
header { display: flex; align-items: center; gap: 1em; background: #20364d; color: #fff; padding: 6px 16px; }
header h1 { font-size: 18px; margin: 0; flex: 1; }
main { padding: 8px 16px; max-width: 1248px; }
section { background: #fff; border: 1px solid #d0d4d9; border-radius: 4px; padding: 6px 12px; margin-bottom: 8px; }
h2 { font-size: 16px; margin: 4px 0; } h3 { font-size: 14px; margin: 6px 0 2px; }
.row { margin: 3px 0; } .label { color: #5b6570; margin-right: .4em; margin-left: 1em; }
.row .label:first-child { margin-left: 0; }
table { border-collapse: collapse; width: 100%; font-size: 13px; }
th, td { text-align: left; padding: 2px 6px; border-bottom: 1px solid #eceef1; vertical-align: top; }
#jobs tbody tr { cursor: pointer; } #jobs tbody tr:hover { background: #eef3f8; }
#jobs-section { max-height: 230px; overflow: auto; }
.state-PASSED { color: #11733a; font-weight: 600; } .state-REJECTED, .state-FAILED { color: #b3261e; font-weight: 600; }
.state-IN_DOUBT { color: #9a5b00; font-weight: 600; } .state-CANCELLED { color: #5b6570; }
#error { color: #b3261e; } #message { color: #11733a; }
#confirm { background: #fff6d6; border: 1px solid #e0c060; padding: 4px 8px; margin: 4px 0; }
.images { display: flex; flex-wrap: wrap; gap: 12px; } figure { margin: 4px 0; } figure img { max-height: 220px; max-width: 600px; border: 1px solid #d0d4d9; }
button { font-size: 14px; padding: 3px 10px; }
.hint { font-weight: normal; font-size: 12px; color: #5b6570; margin-left: .6em; }
#audit-section { max-height: 200px; overflow: auto; }
.code-OK { color: #11733a; } .code-refused { color: #b3261e; font-weight: 600; }
#audit-filter label, #recipe-form label { margin-right: .6em; white-space: nowrap; } #recipe-form input[type=number] { width: 5.5em; }
#recipe-confirm { background: #fff6d6; border: 1px solid #e0c060; padding: 4px 8px; margin: 4px 0; }
#audit-error, #recipe-error { color: #b3261e; } #recipe-message { color: #11733a; }
)css";
}

absl::string_view PageJs() {
  return R"js('use strict';
// The operator page: polls /api/cell every second (the server asks the job service only for the
// live jobs), the selected job's details, and every third second the audit trail; actions go
// through a confirmation step and carry the session's CSRF token.
let csrf = '';
let selected = '';
let pending = null;  // the action waiting for confirmation
let recipePending = null;
let recipes = [];
let polls = 0;
const RECIPE_FIELDS = ['radius_min_mm', 'radius_max_mm', 'groove_width_mm', 'groove_depth_mm',
  'pen_diameter_mm', 'ink_speed_mm_s', 'min_coverage', 'max_overflow', 'min_plan_coverage'];
const $ = (id) => document.getElementById(id);
const fmtTime = (ms) => ms ? new Date(ms).toLocaleTimeString() : '–';
const pct = (v) => (100 * v).toFixed(1) + ' %';

function cell(tr, text, cls) {
  const td = document.createElement('td');
  td.textContent = text;
  if (cls) td.className = cls;
  tr.appendChild(td);
  return td;
}

async function api(path, body) {
  const init = body === undefined ? {} : {
    method: 'POST', headers: {'Content-Type': 'application/json', 'X-CSRF-Token': csrf},
    body: JSON.stringify(body)};
  const res = await fetch(path, init);
  const data = await res.json().catch(() => ({}));
  return {status: res.status, data};
}

function showLogin() { $('login').hidden = false; $('app').hidden = true; $('logout-button').hidden = true; }
function showApp() { $('login').hidden = true; $('app').hidden = false; $('logout-button').hidden = false; }

async function login() {
  const r = await api('/api/login', {token: $('login-token').value});
  if (r.status !== 200) { $('who').textContent = 'login refused: ' + (r.data.error || r.status); return; }
  csrf = r.data.csrf;
  $('login-token').value = '';
  $('who').textContent = 'logged in';
  showApp();
  refresh();
}

async function logout() {
  await api('/api/logout', {});
  csrf = ''; selected = ''; recipes = [];
  // Nothing of this session stays for the next one to see or act on.
  for (const t of ['jobs', 'queue', 'audit', 'recipes', 'events']) $(t).tBodies[0].replaceChildren();
  $('recipe-base').replaceChildren();
  for (const id of ['recipe-name', 'resolve-note', 'audit-target', 'audit-window']) $(id).value = '';
  for (const id of ['message', 'error', 'recipe-message', 'recipe-error', 'audit-error']) $(id).textContent = '';
  $('detail').hidden = true;
  hideConfirm(); recipePending = null; $('recipe-confirm').hidden = true;
  $('who').textContent = '';
  showLogin();
}

function busText(bus) {
  if (!bus) return 'not shown (no motion service configured)';
  if (bus.error) return 'unknown: ' + bus.error;
  return (bus.operational ? 'OP' : 'not OP') + ', expected working counter ' + bus.expected_wkc +
      ', ' + bus.drives.length + ' drives' + (bus.estop_pressed ? ', E-STOP PRESSED' : '') +
      (bus.last_error ? ', last error: ' + bus.last_error : '');
}

function renderCell(d) {
  $('current-ball').textContent = d.current ? d.current.ball_id : '–';
  $('current-state').textContent = d.current ? d.current.state : 'idle';
  $('current-state').className = d.current ? 'state-' + d.current.state : '';
  $('bus').textContent = busText(d.bus);
  const q = $('queue').tBodies[0];
  q.replaceChildren();
  for (const j of d.queue) {
    const tr = document.createElement('tr');
    cell(tr, j.ball_id); cell(tr, j.job_id); cell(tr, fmtTime(j.created_ms));
    q.appendChild(tr);
  }
  const t = $('jobs').tBodies[0];
  t.replaceChildren();
  for (const j of d.jobs) {
    const tr = document.createElement('tr');
    tr.dataset.jobId = j.job_id;
    tr.dataset.ball = j.ball_id;
    cell(tr, j.ball_id); cell(tr, j.state, 'state-' + j.state); cell(tr, fmtTime(j.updated_ms));
    cell(tr, j.metrics.coverage ? pct(j.metrics.coverage) : '–');
    cell(tr, j.metrics.coverage ? pct(j.metrics.overflow_of_ink) : '–');
    cell(tr, j.reason);
    tr.addEventListener('click', () => select(j.job_id));
    t.appendChild(tr);
  }
}

function limitText(value, limit, atLeast) {
  if (!limit) return pct(value);
  return pct(value) + (atLeast ? ' (recipe: at least ' : ' (recipe: at most ') + pct(limit) + ')';
}

function renderDetail(d) {
  const j = d.job;
  $('detail').hidden = false;
  $('detail-id').textContent = j.job_id;
  $('detail-ball').textContent = j.ball_id;
  $('detail-state').textContent = j.state;
  $('detail-state').className = 'state-' + j.state;
  $('detail-reason').textContent = j.reason || '–';
  const inspected = j.metrics.coverage > 0 || j.state === 'PASSED' || j.state === 'REJECTED';
  $('detail-coverage').textContent = inspected ? limitText(j.metrics.coverage, d.recipe && d.recipe.min_coverage, true) : '–';
  $('detail-overflow').textContent = inspected ? limitText(j.metrics.overflow_of_ink, d.recipe && d.recipe.max_overflow, false) : '–';
  const m = j.metrics;
  $('detail-robot').textContent = m.robot_time_s > 0
      ? `${m.robot_time_s.toFixed(1)} s: inking ${m.inking_s.toFixed(1)} s, overhead ${m.overhead_s.toFixed(1)} s (park moves ${(m.park_in_s + m.park_out_s).toFixed(1)} s)`
      : '–';
  $('cancel-action').hidden = j.state !== 'REGISTERED';
  $('resolve-action').hidden = j.state !== 'IN_DOUBT';
  const ev = $('events').tBodies[0];
  ev.replaceChildren();
  for (const e of d.events) {
    const tr = document.createElement('tr');
    cell(tr, fmtTime(e.at_ms)); cell(tr, e.from || '–'); cell(tr, e.to, 'state-' + e.to); cell(tr, e.reason);
    ev.appendChild(tr);
  }
  for (const kind of ['preview', 'overlay', 'trajectory']) {
    const fig = $(kind);
    const has = j['has_' + kind];
    fig.hidden = !has;
    const src = '/api/image?id=' + encodeURIComponent(j.job_id) + '&kind=' + kind;
    if (has && fig.querySelector('img').getAttribute('src') !== src) fig.querySelector('img').src = src;
  }
}

async function select(id) {
  if (id !== selected) { $('message').textContent = ''; $('error').textContent = ''; hideConfirm(); }
  selected = id;
  const r = await api('/api/job?id=' + encodeURIComponent(id));
  if (r.status === 200) renderDetail(r.data);
}

function ask(text, action) {
  pending = action;
  $('confirm-text').textContent = text + ' ';
  $('confirm').hidden = false;
}
function hideConfirm() { pending = null; $('confirm').hidden = true; }

function askResolve() {
  const v = $('resolve-inked').value;
  if (!v) { $('error').textContent = 'Say whether the ball was inked.'; return; }
  const inked = v === 'inked';
  const note = $('resolve-note').value;
  ask('Resolve job ' + selected + ' as ' + (inked ? 'INKED (it goes on to inspection)' : 'NOT INKED (it ends FAILED)') + '?',
      () => act('/api/resolve', {job_id: selected, inked, note}, 'Resolved: '));
}

function askCancel() {
  ask('Cancel queued job ' + selected + '?', () => act('/api/cancel', {job_id: selected, reason: 'cancelled on the operator page'}, 'Cancelled: '));
}

async function act(path, body, done) {
  hideConfirm();
  $('message').textContent = ''; $('error').textContent = '';
  const r = await api(path, body);
  if (r.status === 200) {
    $('message').textContent = done + r.data.job.job_id + ' is now ' + r.data.job.state;
  } else {
    $('error').textContent = 'Refused (' + (r.data.code || r.status) + '): ' + (r.data.error || 'no answer');
  }
  await refresh();
  await refreshAudit();
}

function renderAudit(d) {
  const t = $('audit').tBodies[0];
  t.replaceChildren();
  for (const a of d.records) {
    const tr = document.createElement('tr');
    cell(tr, fmtTime(a.at_ms));
    cell(tr, a.identity ? a.identity + ' (' + a.role + ')' : '–');
    cell(tr, a.peer); cell(tr, a.method); cell(tr, a.target || '–');
    cell(tr, a.code, a.code === 'OK' ? 'code-OK' : 'code-refused');
    cell(tr, a.message);
    t.appendChild(tr);
  }
}

async function refreshAudit() {
  const q = new URLSearchParams();
  const target = $('audit-target').value.trim();
  if (target) q.set('job', target);
  if ($('audit-window').value) q.set('minutes', $('audit-window').value);
  const r = await api('/api/audit' + (q.toString() ? '?' + q : ''));
  if (r.status === 200) { $('audit-error').textContent = ''; renderAudit(r.data); return; }
  $('audit').tBodies[0].replaceChildren();
  $('audit-error').textContent = 'Not shown (' + (r.data.code || r.status) + '): ' + (r.data.error || '');
}

const num = (v) => (v === undefined || v === null) ? '–' : String(Math.round(v * 1000) / 1000);

function renderRecipes() {
  const t = $('recipes').tBodies[0];
  t.replaceChildren();
  const base = $('recipe-base');
  const chosen = base.value;
  base.replaceChildren();
  for (const r of recipes) {
    const tr = document.createElement('tr');
    tr.dataset.recipe = r.name;
    cell(tr, r.name); cell(tr, r.version ? String(r.version) : 'built in');
    cell(tr, num(r.radius_min_mm) + '–' + num(r.radius_max_mm));
    cell(tr, num(r.groove_width_mm) + ' × ' + num(r.groove_depth_mm));
    cell(tr, num(r.pen_diameter_mm)); cell(tr, num(r.ink_speed_mm_s));
    cell(tr, pct(r.min_coverage)); cell(tr, pct(r.max_overflow));
    cell(tr, r.min_plan_coverage === undefined ? '–' : pct(r.min_plan_coverage));
    t.appendChild(tr);
    const o = document.createElement('option');
    o.value = r.name; o.textContent = r.name;
    base.appendChild(o);
  }
  if (chosen) base.value = chosen;
}

// A stored recipe is edited under its own name (saved as its next version); a built-in one is
// a starting point for a new name, since built-ins cannot be replaced.
function fillRecipeForm() {
  const r = recipes.find((x) => x.name === $('recipe-base').value);
  if (!r) return;
  for (const f of RECIPE_FIELDS) $('recipe-' + f).value = r[f] === undefined ? '' : r[f];
  $('recipe-name').value = r.version ? r.name : '';
}

async function refreshRecipes() {
  const r = await api('/api/recipes');
  if (r.status !== 200) return;
  const first = recipes.length === 0;
  // int64 fields come as strings in protobuf's JSON
  recipes = r.data.recipes.map((x) => ({...x, version: Number(x.version)}));
  renderRecipes();
  if (first) fillRecipeForm();
}

function askSaveRecipe() {
  $('recipe-message').textContent = ''; $('recipe-error').textContent = '';
  const recipe = {name: $('recipe-name').value.trim()};
  for (const f of RECIPE_FIELDS) {
    const v = $('recipe-' + f).value;
    if (v === '') continue;
    const x = Number(v);
    if (!Number.isFinite(x)) { $('recipe-error').textContent = f + ': not a number'; return; }
    recipe[f] = x;
  }
  if (!recipe.name) { $('recipe-error').textContent = 'Give the recipe a name.'; return; }
  recipePending = async () => {
    $('recipe-confirm').hidden = true; recipePending = null;
    const r = await api('/api/recipe', {recipe});
    // The table first: "Saved" must not stand beside the old version's row.
    await refreshRecipes();
    if (r.status === 200) {
      $('recipe-message').textContent = 'Saved: ' + r.data.recipe.name + ' version ' + r.data.recipe.version;
    } else {
      $('recipe-error').textContent = 'Refused (' + (r.data.code || r.status) + '): ' + (r.data.error || 'no answer');
    }
    await refreshAudit();
  };
  const old = recipes.find((x) => x.name === recipe.name);
  $('recipe-confirm-text').textContent = (old && old.version
      ? 'Replace recipe ' + recipe.name + ' version ' + old.version + ' with version ' + (old.version + 1)
      : 'Create recipe ' + recipe.name) + ' (new jobs naming it use these values)? ';
  $('recipe-confirm').hidden = false;
}

async function refresh() {
  if (!csrf) return;
  const r = await api('/api/cell');
  if (r.status === 401) { csrf = ''; showLogin(); return; }
  if (r.status === 200) renderCell(r.data);
  if (selected) await select(selected);
  if (polls++ % 3 === 0) await refreshAudit();
  if (recipes.length === 0) await refreshRecipes();
}

async function start() {
  $('login-button').addEventListener('click', login);
  $('login-token').addEventListener('keydown', (e) => { if (e.key === 'Enter') login(); });
  $('logout-button').addEventListener('click', logout);
  $('btn-resolve').addEventListener('click', askResolve);
  $('btn-cancel-job').addEventListener('click', askCancel);
  $('btn-confirm').addEventListener('click', () => { if (pending) pending(); });
  $('btn-back').addEventListener('click', hideConfirm);
  for (const f of RECIPE_FIELDS) {
    const l = document.createElement('label');
    l.textContent = f + ' ';
    const i = document.createElement('input');
    i.type = 'number'; i.step = 'any'; i.id = 'recipe-' + f;
    l.appendChild(i);
    $('recipe-fields').appendChild(l);
  }
  $('recipe-base').addEventListener('change', fillRecipeForm);
  $('audit-target').addEventListener('change', refreshAudit);
  $('audit-window').addEventListener('change', refreshAudit);
  $('btn-audit-selected').addEventListener('click', () => { $('audit-target').value = selected; refreshAudit(); });
  $('btn-save-recipe').addEventListener('click', askSaveRecipe);
  $('btn-recipe-confirm').addEventListener('click', () => { if (recipePending) recipePending(); });
  $('btn-recipe-back').addEventListener('click', () => { recipePending = null; $('recipe-confirm').hidden = true; });
  const r = await api('/api/session');
  if (r.status === 200) { csrf = r.data.csrf; showApp(); refresh(); } else { showLogin(); }
  setInterval(refresh, 1000);
}
document.addEventListener('DOMContentLoaded', start);
)js";
}

}  // namespace inkcell::hmi
