// The dashboard: follows the service's live stream (SSE, 25 Hz) and feeds the 3-D view, the
// plots and the panels; sends commands with the API token (entered once, kept for the
// browser session); drives a replay's time slider when the service replays a log.
import { OrbitControls } from '/web/vendor/three.min.js';
import { View3D } from './view3d.js';
import { Plots } from './plots.js';
import { EventLog, FleetPanel, TeamBadge } from './panels.js';
import { MissionPanel } from './missions.js';

const $ = (id) => document.getElementById(id);
const TOKEN_KEY = 'skyhose-token';

const token = $('token');
token.value = sessionStorage.getItem(TOKEN_KEY) || '';
token.onchange = () => sessionStorage.setItem(TOKEN_KEY, token.value.trim());

// One API call: {status, body} (body parsed as JSON when it is).
async function api(method, path, body) {
  const headers = { 'Content-Type': 'application/json' };
  const t = token.value.trim();
  if (t) headers.Authorization = `Bearer ${t}`;
  try {
    const r = await fetch('/api/v1' + path, { method, headers, body: body === undefined ? undefined : JSON.stringify(body) });
    const text = await r.text();
    let parsed = text;
    try { parsed = JSON.parse(text); } catch (_) { /* not JSON */ }
    if (r.status === 401) token.focus();
    return { status: r.status, body: parsed };
  } catch (e) {
    return { status: 0, body: { code: 'network', message: String(e) } };
  }
}

let view = null;
try {
  view = new View3D($('scene'), OrbitControls);
  $('follow').onchange = (e) => (view.follow = e.target.checked);
} catch (e) {
  $('view-error').hidden = false;
  $('view-error').textContent = `3-D view unavailable (WebGL): ${e.message}`;
}
const plots = new Plots(document);
const fleet = new FleetPanel($('fleet-rows'), $('estimator'), $('control-loop'));
const badge = new TeamBadge($('team-mode'), $('team-reason'), $('clock'));
const events = new EventLog($('event-list'), $('alerts'));
const missions = new MissionPanel(document, api);

$('plots-pause').onclick = (e) => {
  plots.setPaused(!plots.paused);
  e.target.textContent = plots.paused ? 'Resume' : 'Pause';
};
$('plots-window').onchange = (e) => plots.setWindow(Number(e.target.value));

$('estop').onclick = async () => {
  const r = await api('POST', '/commands/estop');
  if (r.status !== 200) events.alert(`emergency stop refused: ${r.status} ${r.body.message || ''}`, 'warn');
};

// Every status document, however it came.
let received = 0;
function show(st) {
  received++;
  window.skyhose = { received, last: st, frames: view && view.frames };
  try {
    badge.update(st);
    fleet.update(st);
    events.update(st);
    missions.update(st);
    plots.add(st);
    if (view) view.update(st);
  } catch (e) {
    console.error('status not shown', e);
  }
}

const streamState = $('stream-state');
let current = null;
function connect(replay) {
  if (current) current.close();
  // EventSource sends no headers: the token goes in the query (reads may need it when the
  // API listens beyond loopback).
  const t = token.value.trim();
  const es = new EventSource('/api/v1/stream' + (t ? `?token=${encodeURIComponent(t)}` : ''));
  current = es;
  token.onchange = () => { sessionStorage.setItem(TOKEN_KEY, token.value.trim()); connect(replay); };
  es.addEventListener('status', (m) => {
    streamState.dataset.state = replay ? 'replay' : 'live';
    streamState.textContent = replay ? 'replay' : 'live';
    show(JSON.parse(m.data));
  });
  es.onerror = () => {
    streamState.dataset.state = 'lost';
    streamState.textContent = 'stream: reconnecting';
  };
}

// A replay: the slider seeks, the button plays and pauses.
function replayBar() {
  $('replay').hidden = false;
  const slider = $('replay-slider'), play = $('replay-play'), time = $('replay-time');
  let dragging = false;
  const render = (i) => {
    slider.min = i.start; slider.max = i.end;
    if (!dragging) slider.value = i.t;
    time.textContent = `${i.t.toFixed(1)} s of ${i.start.toFixed(1)}–${i.end.toFixed(1)} s`;
    play.textContent = i.playing ? 'Pause' : 'Play';
    play.dataset.playing = i.playing;
  };
  const poll = async () => {
    const r = await api('GET', '/replay');
    if (r.status === 200) render(r.body);
  };
  slider.oninput = () => (dragging = true);
  slider.onchange = async () => {
    dragging = false;
    plots.clear();
    const r = await api('POST', '/replay/seek', { t: Number(slider.value) });
    if (r.status === 200) render(r.body);
  };
  play.onclick = async () => {
    const r = await api('POST', `/replay/${play.dataset.playing === 'true' ? 'pause' : 'play'}`);
    if (r.status === 200) render(r.body);
  };
  setInterval(poll, 500);
  poll();
}

(async () => {
  const cfg = await api('GET', '/config');
  const replay = cfg.status === 200 && cfg.body && cfg.body.replay;
  if (cfg.status === 200 && view) view.setSite(cfg.body.safety);
  if (replay) {
    replayBar();
    document.title = 'skyhose · replay';
  }
  connect(!!replay);
})();
