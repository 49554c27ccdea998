// The fleet panel (per vehicle link health, mode, armed, battery, thrust margin), the team
// badge, the events list and the failsafe alerts.

const el = (tag, attrs = {}, text = '') => {
  const e = document.createElement(tag);
  for (const [k, v] of Object.entries(attrs)) e.setAttribute(k, v);
  if (text) e.textContent = text;
  return e;
};

const pct = (x) => (x == null || !Number.isFinite(x) ? '—' : `${(100 * x).toFixed(0)} %`);

// Events that are failsafes (or their consequences) raise an alert.
const FAILSAFE = new Set(['safety', 'link_lost', 'filter_reset', 'withheld', 'estop']);

// Frames a vehicle's link refused: the total, and a warning when any was a signing failure.
function refused(r) {
  if (!r) return ['—', ''];
  const total = r.foreign + r.unsigned + r.bad_signature + r.invalid;
  return [String(total), r.unsigned + r.bad_signature > 0 ? 'bad' : total > 0 ? 'warn' : ''];
}

// A vehicle's safety settings as the service read them: [text, class, title]; the title
// lists every parameter read.
function settings(v) {
  const s = v.settings || {};
  const read = Object.entries(v.parameters || {}).map(([k, x]) => `${k} = ${x}`).join(', ');
  switch (s.state) {
    case 'safe': return ['safe', 'ok', read];
    case 'unsafe': return [`${s.param} = ${s.value}`, 'bad', `${s.reason}${read ? ' · read: ' + read : ''}`];
    case 'unanswered': return [`${s.param}?`, 'bad', `${s.param} not answered: the vehicle is not armed or commanded`];
    case 'reading': return ['reading…', 'warn', read];
    default: return ['—', '', ''];
  }
}

// The attitude loop as identified (t63 = delay + time constant of its slower channel) and
// the cascade's least delay margin on it; the lag modelled until then.
function attitudeLoop(v) {
  const f = v.attitude_loop;
  const lag = Number.isFinite(v.modelled_lag) ? `${(1000 * v.modelled_lag).toFixed(0)} ms` : '—';
  if (!f) return [lag, '', 'the attitude lag the cascade models (not identified)'];
  const ch = (c, n) => `${n}: τ ${(1000 * c.tau).toFixed(0)} ms, d ${(1000 * c.delay).toFixed(0)} ms, g ${c.gain.toFixed(2)}`;
  const dm = Number.isFinite(v.delay_margin) ? ` · delay margin ${(1000 * v.delay_margin).toFixed(0)} ms` : '';
  return [lag, 'ok', `identified ${ch(f.x, 'x')}; ${ch(f.y, 'y')}${dm}`];
}

export class FleetPanel {
  constructor(tbody, estimator, loop) {
    this.tbody = tbody;
    this.estimator = estimator;
    this.loop = loop;
  }

  update(st) {
    const rows = (st.vehicles || []).map((v) => {
      const tr = el('tr', { 'data-sysid': v.sysid });
      const margin = v.max_thrust > 0 ? (v.thrust_ceiling - v.thrust) / v.max_thrust : null;
      const cells = [
        [String(v.sysid), ''],
        [`${v.rate.toFixed(0)} Hz`, v.silent ? 'bad' : v.rate < 20 ? 'warn' : 'ok'],
        [v.since_heard < 0 ? 'never' : `${v.since_heard.toFixed(2)} s`, v.silent ? 'bad' : ''],
        [pct(v.loss), v.loss > 0.1 ? 'bad' : v.loss > 0.01 ? 'warn' : ''],
        [v.mode || '—', v.offboard ? 'ok' : ''],
        [v.armed == null ? '—' : v.armed ? 'armed' : 'disarmed', v.armed ? 'warn' : ''],
        [pct(v.battery), v.battery != null && v.battery < 0.25 ? 'bad' : ''],
        [pct(margin), margin != null && margin < 0.05 ? 'bad' : margin != null && margin < 0.15 ? 'warn' : ''],
        [Number.isFinite(v.thrust_effectiveness) ? v.thrust_effectiveness.toFixed(2) : '—',
          Math.abs((v.thrust_effectiveness ?? 1) - 1) > 0.1 ? 'warn' : ''],
        attitudeLoop(v),
        refused(v.refused),
        settings(v),
      ];
      for (const [text, cls, title] of cells) {
        const attrs = cls ? { class: cls } : {};
        if (title) attrs.title = title;
        tr.appendChild(el('td', attrs, text));
      }
      return tr;
    });
    this.tbody.replaceChildren(...rows);
    const e = st.estimate;
    if (e && e.on_ground) {
      // What the service knows on the ground: where the vehicles stand, not the hose's shape.
      this.estimator.textContent = 'estimator: on the ground, the hose lying between the vehicles (its shape not estimated: the filter runs in flight)';
    } else if (e) {
      const s = Number.isFinite(e.sigma_x0) ? `σ(x₀) ${(100 * e.sigma_x0).toFixed(1)} cm` : '';
      this.estimator.textContent = `estimator: NIS/dof ${e.mean_nis.toFixed(2)}, ${e.resets} resets, ${e.rejected} measurements refused ${s ? '· ' + s : ''}`;
    }
    const l = st.tick_latency;
    const c = st.deadline_miss_causes;
    if (this.loop && l && c) {
      const why = st.deadline_misses > 0
        ? ` (CPU contention ${c.cpu_contention}, not scheduled ${c.not_scheduled}, own work ${c.own_work})` : '';
      this.loop.textContent = `control loop: work p99 ${l.p99_ms.toFixed(2)} ms, wake-up p99 ${l.late_p99_ms.toFixed(2)} ms · ${st.deadline_misses} deadline misses${why}`;
      this.loop.className = `small ${c.own_work > 0 ? 'bad' : st.deadline_misses > 0 ? 'warn' : ''}`;
    }
  }
}

export class TeamBadge {
  constructor(badge, reason, clock) {
    Object.assign(this, { badge, reason, clock });
  }

  update(st) {
    const m = (st.team && st.team.mode) || 'unknown';
    this.badge.dataset.mode = m;
    this.badge.textContent = m.replace('_', ' ');
    this.reason.textContent = (st.team && st.team.reason) || '';
    this.reason.title = this.reason.textContent;
    this.clock.textContent = `t = ${st.t.toFixed(2)} s`;
  }
}

export class EventLog {
  constructor(list, alerts) {
    this.list = list;
    this.alerts = alerts;
    this.seen = new Set();
    this.lastMode = null;
  }

  key(e) {
    return `${e.t}|${e.event}|${e.vehicle}|${e.detail}`;
  }

  alert(text, level = 'bad') {
    const a = el('div', { class: `alert ${level === 'warn' ? 'warn' : ''}` });
    a.appendChild(el('strong', {}, level === 'warn' ? 'warning' : 'FAILSAFE'));
    a.appendChild(el('span', {}, text));
    const close = el('button', { 'aria-label': 'dismiss' }, '×');
    close.onclick = () => a.remove();
    a.appendChild(close);
    this.alerts.prepend(a);
    while (this.alerts.children.length > 4) this.alerts.lastChild.remove();
  }

  update(st) {
    for (const e of st.events || []) {
      const k = this.key(e);
      if (this.seen.has(k)) continue;
      this.seen.add(k);
      const who = e.vehicle == null ? '' : ` vehicle ${e.vehicle}:`;
      const li = el('li', { class: FAILSAFE.has(e.event) ? 'safety' : '' });
      li.appendChild(el('span', { class: 'when' }, `${e.t.toFixed(2)} s`));
      li.appendChild(el('span', { class: 'tag' }, e.event));
      li.appendChild(document.createTextNode(`${who} ${e.detail}`));
      this.list.prepend(li);
      while (this.list.children.length > 200) this.list.lastChild.remove();
      if (FAILSAFE.has(e.event) && this.lastMode !== null) this.alert(`${e.t.toFixed(2)} s ·${who} ${e.detail}`);
    }
    const mode = st.team && st.team.mode;
    if (mode === 'estopped' && this.lastMode !== null && this.lastMode !== 'estopped') {
      this.alert(`emergency stop: ${st.team.reason}`);
    }
    this.lastMode = mode || this.lastMode;
  }
}
