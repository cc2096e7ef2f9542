// The dashboard page: WebSocket client, crew panel, roll call, replay controls, alerts.
import { BuildingMap, CREW_COLOURS, FIRE_RGB, drawScaleBar, legendItems } from '/static/map.js';

const $ = id => document.getElementById(id);
const map = new BuildingMap($('floors'));
const colours = {};
const state = { layout: null, frame: null, par: null, replay: null, catalog: null, view: 'live', frames: 0,
  lastStatus: {}, errors: [], hello: null, spoken: {} };
let ws = null;
let audio = null;

const esc = v => String(v).replace(/[&<>"']/g, ch => ({ '&': '&amp;', '<': '&lt;', '>': '&gt;', '"': '&quot;', "'": '&#39;' }[ch]));

function send(obj) { if (ws && ws.readyState === WebSocket.OPEN) ws.send(JSON.stringify(obj)); }

function fmtTime(s) {
  const m = Math.floor(s / 60), r = Math.floor(s % 60);
  return `${String(m).padStart(2, '0')}:${String(r).padStart(2, '0')}`;
}

function beep(urgent) {
  if (!$('sound').checked) return;
  try {
    audio = audio || new (window.AudioContext || window.webkitAudioContext)();
    const t = audio.currentTime;
    [0, 0.25, 0.5].slice(0, urgent ? 3 : 1).forEach((dt, i) => {
      const o = audio.createOscillator(), g = audio.createGain();
      o.frequency.value = i % 2 ? 660 : 880; o.type = 'square';
      g.gain.setValueAtTime(0.08, t + dt); g.gain.exponentialRampToValueAtTime(0.0001, t + dt + 0.2);
      o.connect(g).connect(audio.destination); o.start(t + dt); o.stop(t + dt + 0.22);
    });
  } catch (e) { /* audio unavailable: the banner still shows */ }
}

function legend() {
  $('legend').innerHTML = legendItems().map(([n, c]) => `<span><i style="background:rgb(${c.join(',')})"></i>${n}</span>`).join('')
    + '<span><i style="border:2px dashed #4aa3ff;border-radius:50%;background:transparent"></i>position ± uncertainty</span>';
}

function onLayout(layout) {
  state.layout = layout;
  map.setLayout(layout);
  drawScaleBar($('scalebar'), map.cell, layout.cell_m);
  if (state.frame && state.frame.source === state.view) map.draw(state.frame, colours);
}

const STATUS_TEXT = { ok: 'OK', arrived: 'at target', out: 'out', caution: 'caution', 'low air': 'low air',
  'no route': 'no route', danger: 'DANGER', mayday: 'MAYDAY' };
const ALERTS = ['mayday', 'danger', 'no route', 'low air'];
// colour thresholds of the bars: the server's status thresholds (firenav/dashboard/messages.py: DOSE_CAUTION,
// DOSE_DANGER, AIR_CAUTION; the low-air alarm is NFPA 1981's 33 %)
const DOSE_CAUTION = 0.3, DOSE_DANGER = 0.5, AIR_CAUTION = 0.5, AIR_ALARM = 0.33;

// one step in words, as the card shows it: 'back out 1 m', 'turn left', 'forward 6 m'
function stepText(s) { return s.kind + (s.distance_m ? ` ${Math.round(s.distance_m)} m` : ''); }
// the cue a card shows: the step now and the look-ahead said with it (the same structure the spoken words come from)
function cueText(g) {
  const head = g.cue === g.step.kind ? stepText(g.step) : `${g.cue}: ${stepText(g.step)}`;
  return [head, ...g.then.map(stepText)].join(', then ');
}
// the key of what the card shows: spoken words are shown only while they belong to it
function cueKey(g) { return JSON.stringify([g.cue, g.step.kind, g.then.map(s => s.kind), g.mode]); }

function card(ff, k) {
  const g = ff.guidance, colour = colours[ff.id];
  const air = g && g.air_remaining != null ? g.air_remaining : null;
  const dose = g ? g.heat_dose : 0;
  const airCol = air == null ? '#555' : (air <= AIR_ALARM ? '#ff4d4f' : air <= AIR_CAUTION ? '#f0b429' : '#3fb950');
  const doseCol = dose >= DOSE_DANGER ? '#ff4d4f' : dose >= DOSE_CAUTION ? '#f0b429' : '#3fb950';
  const cue = ff.outcome ? ({ out: 'Out of the building', burnt: 'Down: caught by fire', incapacitated: 'Down: heat incapacitation',
    timeout: 'Incident ended', success: 'Reached the target' }[ff.outcome] || ff.outcome)
    : (g ? cueText(g) : '');
  // the words last spoken, but only while they are about the cue on the card: a card once showed "back out 1 m"
  // above the words of the cue before it, "In 2 metres, turn left"
  if (g && g.spoken) state.spoken[ff.id] = { text: g.spoken, key: cueKey(g) };
  const said = g && state.spoken[ff.id] && state.spoken[ff.id].key === cueKey(g) ? state.spoken[ff.id].text : null;
  const spoken = !ff.outcome && g ? (said ? `said: “${said}”` : `why: ${g.reason}`) : '';
  const airMin = ff.air_min != null ? ff.air_min : (air == null ? null : air * 17);  // 1,700 L at 100 L/min
  const tte = g && g.time_to_exit_s != null && !ff.outcome ? `${Math.round(g.time_to_exit_s)} s to exit` : '';
  let parHtml = '';
  if (state.par && state.par.asked.includes(ff.id)) {
    const t = state.par.confirmed[ff.id];
    parHtml = t != null ? `<div class="parmark yes">PAR ✓ confirmed at ${fmtTime(t)}</div>`
      : `<div class="parmark ${state.par.complete ? 'no' : ''}">PAR ${state.par.complete ? '✗ not confirmed' : '… waiting'}</div>`;
  }
  const alert = ALERTS.includes(ff.status);
  return `<div class="card ${alert ? 'alert' : ''}" style="--c:${colour}" data-id="${esc(ff.id)}" data-status="${esc(ff.status)}">
    <div class="top"><span class="name">${esc(ff.name)}</span><span class="floorl">${esc(ff.id)} · floor ${ff.position.floor} · ±${ff.position.uncertainty_m} m</span>
      <span class="badge ${ff.status.replace(' ', '-')}">${STATUS_TEXT[ff.status] || ff.status}</span></div>
    <div class="cue">${esc(cue)}<small>${esc(spoken)}</small></div>
    <div class="meters">
      <span>air</span><div class="bar"><div style="width:${air == null ? 0 : Math.round(air * 100)}%;background:${airCol}"></div></div><span class="airmin" title="${air == null ? '' : Math.round(air * 100) + ' % of the cylinder'}">${airMin == null ? '–' : Math.floor(airMin) + ' min'}</span>
      <span>heat dose</span><div class="bar"><div style="width:${Math.min(100, Math.round(dose * 100))}%;background:${doseCol}"></div></div><span>${Math.round(dose * 100)} %</span>
    </div>
    <div class="floorl">${tte}${g && g.mode === 'exit' && !ff.outcome ? ' · heading out' : ''}</div>${ff.detected_cue && !ff.outcome ? `<div class="floorl detcue">camera: ${esc(ff.detected_cue)}</div>` : ''}${parHtml}</div>`;
}

function renderCrew() {
  const fr = state.frame;
  if (!fr) return;
  $('crew').innerHTML = fr.firefighters.map(card).join('');
}

function renderBanner(fr) {
  const urgent = fr.firefighters.filter(f => f.status === 'mayday' || f.status === 'danger');
  const warn = fr.firefighters.filter(f => f.status === 'low air' || f.status === 'no route');
  const b = $('banner');
  if (!urgent.length && !warn.length) { b.className = 'banner hidden'; b.textContent = ''; return; }
  const parts = urgent.map(f => `${f.status.toUpperCase()} ${f.name} (${f.id}), floor ${f.position.floor}${f.outcome ? ': ' + f.outcome : f.status === 'danger' ? ': heat dose ' + Math.round(f.guidance.heat_dose * 100) + ' %' : ''}`)
    .concat(warn.map(f => `${f.status.toUpperCase()} ${f.name} (${f.id})`));
  b.textContent = parts.join('   ·   ');
  b.className = 'banner' + (urgent.length ? ' flash' : ' warn');
}

function alerts(fr) {
  let urgent = false, any = false;
  for (const f of fr.firefighters) {
    const prev = state.lastStatus[f.id];
    if (prev !== undefined && prev !== f.status) {
      if (f.status === 'mayday' || f.status === 'danger') urgent = true;
      else if (f.status === 'low air' || f.status === 'no route') any = true;
    }
    state.lastStatus[f.id] = f.status;
  }
  if (urgent || any) beep(urgent);
}

function onFrame(fr) {
  if (fr.source !== state.view) return;
  state.frame = fr;
  state.frames += 1;
  fr.firefighters.forEach((f, k) => { if (!colours[f.id]) colours[f.id] = CREW_COLOURS[k % CREW_COLOURS.length]; });
  map.flashOn = !map.flashOn;
  map.draw(fr, colours);
  $('clock').textContent = fmtTime(fr.time_s);
  $('incident').textContent = fr.source === 'live' ? `live · incident ${fr.incident + 1}` : 'replay';
  $('coverage').textContent = `fire ${(fr.fire.coverage * 100).toFixed(1)} % of floor area`;
  renderCrew();
  renderBanner(fr);
  alerts(fr);
  if (state.replay) { $('slider').value = fr.seq; $('steplabel').textContent = `${fr.seq} / ${state.replay.steps - 1}`; }
  document.body.dataset.seq = String(fr.seq);
}

function onPar(par) {
  state.par = par.par_id > 0 ? par : null;
  const btn = $('par');
  btn.classList.toggle('due', !!par.recommended);
  btn.title = par.recommended || '';
  let html = '';
  if (par.par_id > 0) {
    const n = Object.keys(par.confirmed).length, names = id => {
      const f = state.frame && state.frame.firefighters.find(x => x.id === id); return esc(f ? `${f.name} (${id})` : id); };
    html = `<b>PAR #${par.par_id}</b> at ${fmtTime(par.started_s)}: <b id="par-count">${n}/${par.asked.length}</b> confirmed`
      + (par.missing.length ? `; ${par.complete ? 'not confirmed' : 'waiting for'}: <span id="par-missing">${par.missing.map(names).join(', ')}</span>` : ' — all accounted for')
      + (par.complete ? '' : ' …');
  } else html = 'No roll call yet.';
  if (par.recommended) html += `<br><span style="color:#f0b429">Due: ${par.recommended}</span>`;
  $('parstatus').innerHTML = html;
  $('parstatus').dataset.parId = String(par.par_id);
  renderCrew();
}

function onCatalog(cat) {
  state.catalog = cat;
  const sel = $('source');
  const opts = [];
  if (cat.live) opts.push('<option value="live">live incident</option>');
  for (const r of cat.replays) opts.push(`<option value="${esc(r.id)}">${r.kind === 'recording' ? '⏺' : '▣'} ${esc(r.title)}</option>`);
  sel.innerHTML = opts.join('') || '<option value="">(nothing to show)</option>';
  sel.value = state.view;
}

function onReplay(rep) {
  state.replay = rep;
  $('replaybar').classList.remove('hidden');
  $('slider').max = String(rep.steps - 1);
  $('slider').value = String(rep.step);
  $('steplabel').textContent = `${rep.step} / ${rep.steps - 1}`;
  $('play').textContent = rep.playing ? '❚❚ pause' : '▶ play';
  $('speed').value = String(rep.speed);
  $('replaynote').textContent = rep.note;
  $('replaybar').dataset.step = String(rep.step);
}

function connect() {
  const proto = location.protocol === 'https:' ? 'wss' : 'ws';
  const token = new URLSearchParams(location.search).get('token');
  ws = new WebSocket(`${proto}://${location.host}/ws${token ? '?token=' + encodeURIComponent(token) : ''}`);
  ws.onopen = () => { $('conn').textContent = 'connected'; $('conn').className = 'conn up'; };
  ws.onclose = () => { $('conn').textContent = 'disconnected'; $('conn').className = 'conn down'; setTimeout(connect, 2000); };
  ws.onmessage = ev => {
    const m = JSON.parse(ev.data);
    switch (m.type) {
      case 'hello': state.hello = m; $('speed').innerHTML = m.speeds.map(s => `<option value="${s}">${s}x</option>`).join(''); break;
      case 'catalog': onCatalog(m); if (!m.live && m.replays.length && state.view === 'live') choose(m.replays[0].id); liveOnly(); break;
      case 'layout': onLayout(m); break;
      case 'frame': onFrame(m); break;
      case 'par': onPar(m); break;
      case 'replay': onReplay(m); break;
      case 'error': state.errors.push(m.report); console.warn('server:', m.report.message); break;
      default: break;
    }
  };
}

function liveOnly() {  // a roll call is for the people inside now, not for a replay
  const live = state.view === 'live';
  $('par').disabled = !live;
  if (!live) $('parstatus').textContent = 'Roll call: live incident only.';
  else if (!state.par) $('parstatus').textContent = 'No roll call yet.';
}

function choose(id) {
  state.view = id;
  state.frame = null;
  state.lastStatus = {};
  if (id === 'live') { state.replay = null; $('replaybar').classList.add('hidden'); send({ type: 'watch', source: 'live' }); }
  else send({ type: 'replay', id });
  liveOnly();
  $('source').value = id;
}

$('source').addEventListener('change', e => choose(e.target.value));
$('par').addEventListener('click', () => send({ type: 'par' }));
$('play').addEventListener('click', () => send({ type: state.replay && state.replay.playing ? 'pause' : 'play' }));
$('slider').addEventListener('input', e => send({ type: 'seek', step: Number(e.target.value) }));
$('speed').addEventListener('change', e => send({ type: 'speed', value: Number(e.target.value) }));
for (const k of ['fire', 'heat', 'smoke', 'routes', 'tracks', 'detected']) {
  $(`layer-${k}`).addEventListener('change', e => { map.layers[k] = e.target.checked; if (state.frame) map.draw(state.frame, colours); });
}
window.addEventListener('resize', () => { if (state.layout) onLayout(state.layout); });
legend();
connect();

// for tests and scripts: the page's state and where a cell is drawn
window.firenav = { state, map, FIRE_RGB, send, choose };
