// The mission panel: a shipped mission or one pasted and edited, validated (an error is
// shown at its step), started, paused, resumed, aborted, with its progress; team commands.

// Shipped missions (the same steps as examples/mission.py's demo, and two shorter ones).
export const SHIPPED = [
  {
    name: 'demo: take off, hold, move 1 m, track, land',
    steps: [
      { kind: 'takeoff', height: 2.5 },
      { kind: 'hold', duration: 2 },
      { kind: 'move', formation: { offset: [1, 0, 0] }, duration: 8 },
      { kind: 'track', trajectory: { kind: 'paper', scale: 0.25, speed: 0.5 }, duration: 16, ramp: 4 },
      { kind: 'land' },
    ],
  },
  {
    name: 'hold and move (team already flying)',
    steps: [
      { kind: 'hold', duration: 2 },
      { kind: 'move', formation: { offset: [0.5, 0, 0] }, duration: 6 },
      { kind: 'hold', duration: 3 },
    ],
  },
  {
    name: 'take off, hold, land',
    steps: [{ kind: 'takeoff', height: 2.0 }, { kind: 'hold', duration: 5 }, { kind: 'land' }],
  },
];

function describe(step) {
  switch (step && step.kind) {
    case 'takeoff': return `take off to ${step.height} m`;
    case 'hold': return `hold ${step.duration} s`;
    case 'move': {
      const f = step.formation || {};
      const where = f.offset ? `by [${f.offset.join(', ')}] m` : f.x0 ? `to x₀ = [${f.x0.join(', ')}] m` : JSON.stringify(f);
      return `move ${where} in ${step.duration} s`;
    }
    case 'track': return `track ${step.trajectory && step.trajectory.kind} for ${step.duration} s`;
    case 'land': return 'land';
    default: return JSON.stringify(step);
  }
}

export class MissionPanel {
  // `api(method, path, body)` answers {status, body}.
  constructor(root, api) {
    this.api = api;
    const $ = (id) => root.querySelector('#' + id);
    Object.assign(this, {
      choice: $('mission-choice'), text: $('mission-text'), steps: $('mission-steps'), message: $('mission-message'),
      progress: $('mission-progress'), state: $('mission-state'), rehearsal: $('rehearsal'),
    });
    SHIPPED.forEach((m, k) => this.choice.appendChild(new Option(m.name, String(k))));
    this.choice.appendChild(new Option('(edited)', 'edited'));
    this.choice.onchange = () => this.choose();
    this.text.oninput = () => ((this.choice.value = 'edited'), this.showSteps(this.parse(true)));
    this.choose();
    $('validate').onclick = () => this.validate();
    $('start').onclick = () => this.start();
    $('rehearse').onclick = () => this.rehearse();
    for (const action of ['pause', 'resume', 'abort']) $(action).onclick = () => this.action(action);
    root.querySelectorAll('[data-command]').forEach((b) => (b.onclick = () => this.command(b.dataset.command)));
    this.current = null;
  }

  choose() {
    const m = SHIPPED[Number(this.choice.value)];
    if (!m) return;
    this.text.value = JSON.stringify(m, null, 2);
    this.showSteps(m);
    this.say('');
  }

  say(text, level = '') {
    this.message.textContent = text;
    this.message.className = `message ${level}`;
  }

  parse(quiet) {
    try {
      return JSON.parse(this.text.value);
    } catch (e) {
      if (!quiet) this.say(`not JSON: ${e.message}`, 'bad');
      return null;
    }
  }

  // The steps listed under the editor; `invalid` = {step, text} marks one.
  showSteps(m, invalid, current) {
    const steps = (m && Array.isArray(m.steps) && m.steps) || [];
    this.steps.replaceChildren(...steps.map((s, k) => {
      const li = document.createElement('li');
      li.textContent = describe(s);
      if (invalid && invalid.step === k) {
        li.className = 'invalid';
        const why = document.createElement('span');
        why.className = 'why';
        why.textContent = invalid.text;
        li.appendChild(why);
      } else if (current === k) {
        li.className = 'current';
      }
      return li;
    }));
  }

  // Shows an API error: a mission's at its step, anything else as a message.
  showError(r, m) {
    const b = r.body || {};
    const d = b.details;
    if (d && Number.isInteger(d.step)) {
      const value = d.value === undefined ? '' : ` = ${JSON.stringify(d.value)}`;
      this.showSteps(m, { step: d.step, text: `${d.field || ''}${value}: ${d.reason || b.message}` });
    }
    this.say(`${r.status} ${b.code || ''}: ${b.message || JSON.stringify(b)}`, 'bad');
  }

  async validate() {
    const m = this.parse();
    if (!m) return null;
    const r = await this.api('POST', '/missions/validate', m);
    if (r.status !== 200) {
      this.showError(r, m);
      return null;
    }
    const a = r.body.assessment || {};
    this.showSteps(m);
    this.say(`valid: ${a.duration?.toFixed(0)} s, peak tilt ${a.peak_tilt_deg?.toFixed(1)}°, peak thrust ${(100 * a.peak_thrust_fraction).toFixed(0)} %, separation ≥ ${a.min_separation?.toFixed(2)} m`, 'ok');
    return m;
  }

  // The stored mission for the editor's text: the one rehearsed, if the text is unchanged
  // since (a rehearsal belongs to a stored mission), else a new one.
  async stored(m) {
    if (this.rehearsed && this.rehearsed.text === this.text.value) return this.rehearsed.id;
    const c = await this.api('POST', '/missions', m);
    if (c.status !== 200 && c.status !== 201) {
      this.showError(c, m);
      return null;
    }
    return c.body.id;
  }

  async start() {
    const m = await this.validate();
    if (!m) return;
    const id = await this.stored(m);
    if (id == null) return;
    const s = await this.api('POST', `/missions/${id}/start`);
    if (s.status !== 200) return this.showError(s, m);
    this.say(`mission ${id} started`, 'ok');
  }

  // Rehearses the editor's mission (stored first) and follows the rehearsal to its report.
  async rehearse() {
    const m = await this.validate();
    if (!m) return;
    const id = await this.stored(m);
    if (id == null) return;
    this.rehearsed = { text: this.text.value, id };
    const r = await this.api('POST', `/missions/${id}/rehearse`);
    if (r.status !== 200) return this.showError(r, m);
    const job = r.body;
    this.showRehearsal(job);
    while (true) {
      await new Promise((done) => setTimeout(done, 500));
      const g = await this.api('GET', `/rehearsals/${job.id}`);
      if (g.status !== 200) return this.showError(g, m);
      this.showRehearsal(g.body);
      if (g.body.state === 'done') return;
    }
  }

  showRehearsal(j) {
    const r = j.report;
    if (!r) {
      this.rehearsal.textContent = `rehearsal ${j.id} of mission ${j.mission}: ${j.flown} / ${j.seeds} flights`;
      this.rehearsal.dataset.verdict = '';
      return;
    }
    const worst = r.x0_error ? `${r.x0_error.worst.toFixed(3)} m` : '–';
    const verdict = r.verdict.go ? 'GO' : `NO-GO (${r.verdict.missed.join('; ')})`;
    this.rehearsal.textContent = `rehearsal ${j.id} of mission ${j.mission}: ${j.seeds} flights, completion ${(100 * r.completion_rate).toFixed(0)} %, worst |x0 − x0d| ${worst}: ${verdict}`;
    this.rehearsal.dataset.verdict = r.verdict.go ? 'go' : 'nogo';
  }

  async action(what) {
    if (!this.current) return this.say('no mission to ' + what, 'bad');
    const r = await this.api('POST', `/missions/${this.current.id}/${what}`);
    if (r.status !== 200) this.showError(r, this.current.mission);
    else this.say(`mission ${this.current.id}: ${what}`, 'ok');
  }

  async command(what) {
    const body = what === 'takeoff' ? { height: 2.5 } : undefined;
    const r = await this.api('POST', `/commands/${what}`, body);
    if (r.status !== 200) this.showError(r);
    else this.say(`${what}: sent`, 'ok');
  }

  update(st) {
    const m = st.mission;
    if (!m && this.current && this.current.state === 'running' && !this.fetching) {
      // The mission ended (the status carries only a running one): its final record.
      this.fetching = true;
      this.api('GET', `/missions/${this.current.id}`).then((r) => {
        if (r.status === 200) this.current = r.body;
        this.fetching = false;
      });
    }
    this.current = m || this.current;
    const shown = m || this.current;
    if (!shown) return;
    const frac = shown.duration > 0 ? Math.min(1, shown.progress / shown.duration) : 0;
    this.progress.value = frac;
    const step = shown.step == null ? '' : `, step ${shown.step + 1}/${shown.mission.steps.length}`;
    this.state.textContent = `mission ${shown.id} ${shown.state}${step} · ${shown.progress.toFixed(1)} / ${shown.duration.toFixed(1)} s`;
    this.state.dataset.state = shown.state;
    if (m && m.state === 'running' && this.choice.value !== 'edited' && this.running !== `${m.id}:${m.step}`) {
      this.running = `${m.id}:${m.step}`;
      this.showSteps(m.mission, null, m.step);
    }
  }
}
