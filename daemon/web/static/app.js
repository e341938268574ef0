// microvol's browser interface: one page over the daemon's HTTP/JSON gateway (web_gateway.h).
// Every action is a call of the same gRPC method the CLI and the Python client use, with the
// request and response in protobuf's JSON form (int64 values arrive as strings).

const $ = (id) => document.getElementById(id);
const state = { csrf: '', role: '', session: null, sessions: [], slices: [], tab: 'sessions' };
// Timings of what the page shows, for bench/web_view_bench.py (the last 1000 of each, ms): a
// render's request to its image shown (previews while dragging, full ones), and a camera preview
// frame's capture to its arrival here.
const stats = { previewRenderMs: [], fullRenderMs: [], previewLatencyMs: [] };
window.microvolStats = stats;
const note = (list, ms) => { list.push(ms); if (list.length > 1000) list.shift(); };

// ---- the API ---------------------------------------------------------------------------------

class ApiError extends Error {
  constructor(code, message) { super(message); this.code = code; }
}

async function api(method, request = {}) {
  const reply = await fetch(`/api/v1/${method}`, {
    method: 'POST',
    headers: { 'Content-Type': 'application/json', 'X-Microvol-Csrf': state.csrf },
    body: JSON.stringify(request),
  });
  const body = await reply.json();
  if (!reply.ok) throw new ApiError(body.code, body.message);
  return body;
}

// A server-streaming method: `onMessage` for each message until the stream ends or `signal`
// aborts; resolves with the final status ({code, message}).
async function stream(method, request, onMessage, signal) {
  const reply = await fetch(`/api/v1/${method}`, {
    method: 'POST', signal,
    headers: { 'Content-Type': 'application/json', 'X-Microvol-Csrf': state.csrf },
    body: JSON.stringify(request),
  });
  if (!reply.ok) { const b = await reply.json(); throw new ApiError(b.code, b.message); }
  const reader = reply.body.pipeThrough(new TextDecoderStream()).getReader();
  let buffer = '';
  for (;;) {
    const { value, done } = await reader.read();
    if (done) return { code: 'UNAVAILABLE', message: 'the stream ended without a status' };
    buffer += value;
    let end;
    while ((end = buffer.indexOf('\n\n')) >= 0) {
      const event = buffer.slice(0, end);
      buffer = buffer.slice(end + 2);
      const data = event.split('\n').filter((l) => l.startsWith('data: ')).map((l) => l.slice(6)).join('\n');
      if (!data) continue;  // a keep-alive comment
      if (event.startsWith('event: status')) return JSON.parse(data);
      onMessage(JSON.parse(data));
    }
  }
}

function showError(e) {
  const box = $('error');
  box.textContent = e ? (e.message || String(e)) : '';
  box.hidden = !e;
}

// Runs an action, showing its error (and clearing the last one when it succeeds).
async function guarded(action) {
  try { await action(); showError(null); } catch (e) { if (e.name !== 'AbortError') showError(e); }
}

const png = (b64) => `data:image/png;base64,${b64}`;
const sessionId = () => state.session && state.session.id;

// ---- login and navigation ----------------------------------------------------------------------

async function enter(who) {
  state.csrf = who.csrf;
  state.role = who.role;
  $('who').textContent = `${who.name} (${who.role})`;
  $('login').hidden = true;
  for (const id of ['tabs', 'session-pick', 'logout']) $(id).hidden = false;
  for (const control of document.querySelectorAll('.operator')) {
    control.disabled = who.role !== 'operator';
    control.title = who.role === 'operator' ? '' : 'needs the operator role';
  }
  await refreshSessions();
  show(state.session ? 'capture' : 'sessions');
}

async function login(event) {
  event.preventDefault();
  await guarded(async () => {
    const reply = await fetch('/api/login', {
      method: 'POST', headers: { 'Content-Type': 'application/json' },
      body: JSON.stringify({ token: $('token').value.trim() }),
    });
    const body = await reply.json();
    if (!reply.ok) throw new ApiError(body.code, body.message);
    $('token').value = '';
    await enter(body);
  });
}

function show(tab) {
  if (tab !== 'capture') stopPreview();
  state.tab = tab;
  for (const section of document.querySelectorAll('main > section')) section.hidden = section.id !== tab;
  for (const b of document.querySelectorAll('#tabs button')) b.classList.toggle('active', b.dataset.tab === tab);
  const open = { sessions: refreshSessions, capture: openCapture, segment: previewSegmentation,
    zones: openZones, register: openRegister, view: () => render(false) }[tab];
  if (open && (tab === 'sessions' || state.session)) guarded(open);
}

// ---- sessions ----------------------------------------------------------------------------------

async function refreshSessions() {
  const { sessions } = await api('ListSessions');
  state.sessions = sessions;
  const pick = $('session');
  const current = sessionId() || (sessions.length ? sessions[sessions.length - 1].id : null);
  pick.replaceChildren(...sessions.map((s) => new Option(`${s.id} · ${s.specimen}`, s.id)));
  if (current) { pick.value = current; selectSession(current); }
  const rows = sessions.map((s) => {
    const tr = document.createElement('tr');
    tr.classList.toggle('current', s.id === current);
    for (const v of [s.id, s.specimen, s.stain, s.camera_uri, s.slices_processed,
      `v${s.volume_version} (${s.volume_slices} slices)`, s.processing_paused || 'running']) {
      tr.insertCell().textContent = v;
    }
    tr.onclick = () => { pick.value = s.id; selectSession(s.id); show('capture'); };
    return tr;
  });
  $('session-table').tBodies[0].replaceChildren(...rows);
  const { cameras } = await api('ListCameras');
  $('cameras').replaceChildren(...cameras.map((c) => new Option(c.model, c.uri)));
}

let watch = null;  // the AbortController of the session's event stream

function selectSession(id) {
  const session = state.sessions.find((s) => s.id === id);
  if (!session || (state.session && state.session.id === id)) return;
  state.session = session;
  state.slices = [];
  $('capture-thickness').value = session.default_thickness_um;
  if (watch) watch.abort();
  watch = new AbortController();
  const signal = watch.signal;
  stream('WatchEvents', { session_id: id }, onEvent, signal)
    .then((status) => { if (status.code !== 'OK' && status.code !== 'CANCELLED') showError(new Error(status.message)); })
    .catch((e) => { if (e.name !== 'AbortError') showError(e); });
}

async function createSession(event) {
  event.preventDefault();
  const form = new FormData(event.target);
  const request = Object.fromEntries(form.entries());
  request.pixel_size_um = Number(request.pixel_size_um);
  request.default_thickness_um = Number(request.default_thickness_um);
  await guarded(async () => {
    const session = await api('CreateSession', request);
    state.session = null;
    await refreshSessions();
    $('session').value = session.id;
    selectSession(session.id);
    show('capture');
  });
}

// ---- capture -----------------------------------------------------------------------------------

function onEvent(event) {
  const li = document.createElement('li');
  li.className = event.kind;
  const slice = event.slice_index >= 0 ? ` slice ${event.slice_index}` : '';
  const time = event.time_ns === '0' ? '' : `${new Date(Number(event.time_ns) / 1e6).toLocaleTimeString()} `;
  li.textContent = `${time}${event.kind}${slice}` +
    (event.kind === 'volume' ? ` v${event.volume_version} (${event.count} slices)` : '') +
    (event.message ? ` — ${event.message}` : '');
  $('events').prepend(li);
  while ($('events').children.length > 200) $('events').lastChild.remove();
  if (event.kind === 'committed' && state.tab === 'capture') guarded(refreshSlices);
  if (event.kind === 'volume') {
    guarded(refreshStatus);
    if (state.tab === 'view') render(false);
  }
}

async function openCapture() {
  await Promise.all([refreshSlices(), refreshStatus()]);
}

function showCameraSettings(settings = {}) {
  const form = $('camera-form');
  form.elements.format.value = settings.format || '';
  for (const name of ['width', 'height', 'frame_rate', 'exposure_us', 'gain_db']) {
    form.elements[name].value = settings[name] ? settings[name] : '';
  }
}

async function applyCameraSettings(event) {
  event.preventDefault();
  const form = $('camera-form');
  const settings = { format: form.elements.format.value };
  for (const name of ['width', 'height', 'frame_rate', 'exposure_us', 'gain_db']) {
    settings[name] = Number(form.elements[name].value) || 0;
  }
  await guarded(async () => {
    state.session = await api('SetCameraSettings', { session_id: sessionId(), settings });
    showCameraSettings(state.session.camera_settings);
    // Its own line: the capture status is rewritten whenever a new volume arrives.
    $('camera-note').textContent = 'camera settings stored: the next capture uses them';
  });
}

// What a reduced resolution level of the live volume (the daemon's memory budget) means.
function levelNote(level) {
  return level > 0 ? ` at 1/${2 ** level} resolution (memory budget)` : '';
}

async function refreshStatus() {
  const s = await api('GetSession', { id: sessionId() });
  state.session = s;
  if (!$('camera-form').contains(document.activeElement)) showCameraSettings(s.camera_settings);
  const c = s.camera || {};
  $('capture-status').textContent =
    `${s.slices_processed} processed, ${s.slices_queued} queued, ${s.slices_failed} failed · ` +
    `volume v${s.volume_version} with ${s.volume_slices} slices${levelNote(s.volume_level)} · ` +
    `camera: ${c.frames_delivered || 0} frames, ` +
    `${c.sequence_gaps || 0} dropped, ${c.errors || 0} errors` +
    (s.processing_paused ? ` · paused: ${s.processing_paused}` : '');
}

const thumbnails = new Map();  // "session/index" → PNG data URL

async function refreshSlices() {
  const { slices } = await api('ListSlices', { session_id: sessionId() });
  state.slices = slices;
  const figures = [];
  for (const slice of slices.slice(-24)) {
    const key = `${slice.session_id}/${slice.index}`;
    if (!thumbnails.has(key)) {
      const image = await api('GetSlice', { session_id: sessionId(), index: slice.index, image: 'PROCESSED' })
        .catch(() => null);
      if (image) thumbnails.set(key, png(image.image));
    }
    const figure = document.createElement('figure');
    figure.className = 'slice';
    const img = document.createElement('img');
    if (thumbnails.has(key)) img.src = thumbnails.get(key);
    img.alt = `slice ${slice.index}`;
    const caption = document.createElement('figcaption');
    caption.textContent = `${slice.index} · ${slice.thickness_um} µm` +
      (slice.exposure_us ? ` · ${slice.exposure_us} µs` : '') + (slice.gain_db ? ` · ${slice.gain_db} dB` : '') +
      (slice.excluded ? ' · excluded' : '');
    figure.append(img, caption);
    figures.push(figure);
  }
  $('strip').replaceChildren(...figures);
}

async function captureOne() {
  await guarded(async () => {
    const slice = await api('CaptureSlice', {
      session_id: sessionId(), thickness_um: Number($('capture-thickness').value) || 0,
      notes: $('capture-notes').value,
    });
    $('capture-status').textContent = `captured slice ${slice.index} (${slice.thickness_um} µm)`;
    await refreshSlices();
  });
}

// The camera, live: downscaled JPEG frames, not stored (PreviewCamera), until toggled off or the
// screen changes.
let preview = null;  // its AbortController while it runs

function togglePreview() {
  if (preview) { stopPreview(); return; }
  preview = new AbortController();
  const signal = preview.signal;
  const started = performance.now();
  let frames = 0;
  $('preview').hidden = false;
  $('preview-toggle').textContent = 'Stop preview';
  stream('PreviewCamera', { session_id: sessionId(), max_side: 640, frame_rate: 10 }, (frame) => {
    frames += 1;
    note(stats.previewLatencyMs, Date.now() - Number(frame.time_ns) / 1e6);
    const img = $('preview-image');
    img.src = `data:image/jpeg;base64,${frame.jpeg}`;
    img.dataset.frames = frames;
    img.dataset.sequence = frame.sequence;
    const fps = (frames * 1000) / (performance.now() - started);
    $('preview-info').textContent = `frame ${frame.sequence} · ${frame.camera_width}×${frame.camera_height}` +
      (frame.exposure_us ? ` · ${frame.exposure_us} µs` : '') + (frame.gain_db ? ` · ${frame.gain_db} dB` : '') +
      ` · ${fps.toFixed(1)} frames/s`;
  }, signal)
    .then((status) => { if (status.code !== 'OK' && status.code !== 'CANCELLED') showError(new Error(status.message)); })
    .catch((e) => { if (e.name !== 'AbortError') showError(e); })
    .finally(() => { if (preview && preview.signal === signal) stopPreview(); });
}

function stopPreview() {
  if (preview) preview.abort();
  preview = null;
  $('preview-toggle').textContent = 'Live preview';
}

// ---- segmentation ------------------------------------------------------------------------------

function segmentationParameters(withThreshold) {
  const p = {
    invert: $('seg-invert').checked, channel: $('seg-channel').value,
    disk_diameter: $('seg-disk').value === '' ? undefined : Number($('seg-disk').value), min_size: Number($('seg-min').value) || 0,
  };
  if (withThreshold) p.threshold = Number($('seg-threshold').value);
  return p;
}

let segmentTimer = 0;
let thresholdChosen = false;  // false until the user moves the slider: Otsu's suggestion is used

async function previewSegmentation() {
  const preview = await api('PreviewSegmentation', {
    session_id: sessionId(), index: Number($('seg-index').value),
    parameters: segmentationParameters(thresholdChosen),
  });
  $('seg-image').src = png(preview.png);
  if (preview.threshold_suggested) {
    $('seg-threshold').value = preview.threshold;
    $('seg-otsu').textContent = `Otsu suggests ${preview.threshold}`;
    $('seg-ticks').replaceChildren(new Option('Otsu', preview.threshold));
  }
  $('seg-threshold-value').textContent = preview.threshold;
  $('seg-stats').textContent = `threshold ${preview.threshold}: ${preview.objects} nuclei, ${preview.object_pixels} px`;
  $('seg-image').dataset.threshold = preview.threshold;
}

function schedulePreview() {
  clearTimeout(segmentTimer);
  segmentTimer = setTimeout(() => guarded(previewSegmentation), 120);
}

async function applySegmentation() {
  await guarded(async () => {
    const processing = { ...(state.session.processing || {}), segmentation: segmentationParameters(true) };
    state.session = await api('SetProcessing', { session_id: sessionId(), processing });
    $('seg-stats').textContent += ' · applied to the session (its volume is being rebuilt)';
  });
}

// ---- zones -------------------------------------------------------------------------------------

const zones = { image: null, outlines: [], current: [] };

function zoneNames() {
  const table = state.session.processing && state.session.processing.zones &&
    state.session.processing.zones.table_json;
  if (table) return JSON.parse(table).zones.map((z) => z.name);
  return ['region1', 'region2', 'region3', 'region4'];  // the paper's Table 1
}

async function openZones() {
  $('zone-name').replaceChildren(...zoneNames().map((n) => new Option(n)));
  const index = Number($('zone-index').value);
  const slice = await api('GetSlice', { session_id: sessionId(), index, image: 'PROCESSED' });
  zones.image = new Image();
  zones.image.src = png(slice.image);
  await zones.image.decode();
  zones.outlines = [];
  zones.current = [];
  const canvas = $('zone-canvas');
  canvas.width = zones.image.naturalWidth;
  canvas.height = zones.image.naturalHeight;
  drawZones();
  try {  // the slice's stored outlines, if it has any
    const zoned = await api('MapZones', { session_id: sessionId(), index });
    $('zone-result').src = png(zoned.zoned_png);
  } catch (e) {
    $('zone-result').removeAttribute('src');
  }
}

function drawZones() {
  const canvas = $('zone-canvas');
  const g = canvas.getContext('2d');
  g.drawImage(zones.image, 0, 0);
  g.lineWidth = Math.max(1, canvas.width / 400);
  const names = zoneNames();
  const colours = ['#e6194b', '#3cb44b', '#4363d8', '#f58231', '#911eb4', '#46f0f0'];
  for (const outline of [...zones.outlines, { name: null, points: zones.current }]) {
    if (!outline.points.length) continue;
    g.strokeStyle = outline.name ? colours[names.indexOf(outline.name) % colours.length] : '#ffe119';
    g.beginPath();
    outline.points.forEach(([x, y], i) => (i ? g.lineTo(x, y) : g.moveTo(x, y)));
    if (outline.name) g.closePath();
    g.stroke();
  }
}

function addZonePoint(event) {
  const canvas = $('zone-canvas');
  const box = canvas.getBoundingClientRect();
  const x = ((event.clientX - box.left) * canvas.width) / box.width;
  const y = ((event.clientY - box.top) * canvas.height) / box.height;
  zones.current.push([Math.round(x * 10) / 10, Math.round(y * 10) / 10]);
  drawZones();
}

function closeZone() {
  if (zones.current.length < 3) { showError(new Error('an outline needs at least 3 corners')); return; }
  zones.outlines.push({ name: $('zone-name').value, points: zones.current });
  zones.current = [];
  drawZones();
}

async function storeZones() {
  await guarded(async () => {
    const features = zones.outlines.map((o) => ({
      type: 'Feature',
      geometry: { type: 'Polygon', coordinates: [[...o.points, o.points[0]]] },
      properties: { classification: { name: o.name } },
    }));
    const table = state.session.processing && state.session.processing.zones;
    const zoned = await api('MapZones', {
      session_id: sessionId(), index: Number($('zone-index').value),
      geojson: JSON.stringify({ type: 'FeatureCollection', features }),
      table_json: (table && table.table_json) || '', store: true,
    });
    $('zone-result').src = png(zoned.zoned_png);
  });
}

// ---- registration: the blink comparator --------------------------------------------------------

let blinkTimer = 0;

async function openRegister() {
  await showRegistration();
  await listFlagged();
}

async function showRegistration() {
  const index = Number($('reg-index').value);
  const [registration, blink] = await Promise.all([
    api('GetRegistration', { session_id: sessionId(), index }),
    api('BlinkSlices', { session_id: sessionId(), index, mode: $('reg-mode').value, opacity: Number($('reg-opacity').value) }),
  ]);
  $('reg-image').src = png(blink.png);
  const m = JSON.parse(registration.transform_json).matrix;
  $('reg-info').textContent = `slice ${index} onto ${index - 1}: ${registration.provenance}, score ` +
    `${registration.score.toFixed(3)}${registration.needs_review ? ' — needs review' : ''} · matrix ` +
    m.map((row) => row.map((v) => v.toFixed(3)).join(' ')).join(' | ');
  $('reg-info').dataset.matrix = JSON.stringify(m);
}

async function listFlagged() {
  const items = [];
  for (const slice of state.slices.length ? state.slices : (await api('ListSlices', { session_id: sessionId() })).slices) {
    if (slice.index < 1) continue;
    const r = await api('GetRegistration', { session_id: sessionId(), index: slice.index }).catch(() => null);
    if (!r || !r.needs_review) continue;
    const li = document.createElement('li');
    const link = document.createElement('a');
    link.href = '#';
    link.textContent = `slice ${slice.index} onto ${slice.index - 1} (score ${r.score.toFixed(3)})`;
    link.onclick = (e) => { e.preventDefault(); $('reg-index').value = slice.index; guarded(showRegistration); };
    li.append(link);
    items.push(li);
  }
  if (!items.length) items.push(Object.assign(document.createElement('li'), { textContent: 'none' }));
  $('reg-flagged').replaceChildren(...items);
}

// The paper's corrections, as increments to the current transform.
function nudgeFor(event) {
  const step = event.shiftKey ? 10 : 1;
  switch (event.key) {
    case 'ArrowLeft': return { tx: -step };
    case 'ArrowRight': return { tx: step };
    case 'ArrowUp': return { ty: -step };
    case 'ArrowDown': return { ty: step };
    case '[': return { rotation_deg: -0.5 };
    case ']': return { rotation_deg: 0.5 };
    case '+': case '=': return { scale_x: 0.01, scale_y: 0.01 };
    case '-': return { scale_x: -0.01, scale_y: -0.01 };
    case '<': case ',': return { skew: -0.01 };
    case '>': case '.': return { skew: 0.01 };
    default: return null;
  }
}

async function nudge(event) {
  if (state.tab !== 'register' || state.role !== 'operator') return;
  if (event.target.tagName === 'INPUT' || event.target.tagName === 'SELECT') return;
  const change = nudgeFor(event);
  if (!change) return;
  event.preventDefault();
  await guarded(async () => {
    await api('SetTransform', { session_id: sessionId(), index: Number($('reg-index').value), nudge: change });
    await showRegistration();
  });
}

async function acceptTransform() {
  await guarded(async () => {
    const index = Number($('reg-index').value);
    const r = await api('GetRegistration', { session_id: sessionId(), index });
    await api('SetTransform', { session_id: sessionId(), index, transform_json: r.transform_json });
    await showRegistration();
  });
}

async function toggleBlink() {
  if (blinkTimer) { clearInterval(blinkTimer); blinkTimer = 0; $('reg-blink').textContent = 'Blink'; return; }
  await guarded(async () => {
    const index = Number($('reg-index').value);
    const frames = await Promise.all([1, 0.001].map((opacity) =>
      api('BlinkSlices', { session_id: sessionId(), index, mode: 'blend', opacity })));
    let k = 0;
    blinkTimer = setInterval(() => { $('reg-image').src = png(frames[k++ % 2].png); }, 400);
    $('reg-blink').textContent = 'Stop blinking';
  });
}

// ---- the 3D view -------------------------------------------------------------------------------

// custom: {classifier_json} once the user moved a classifier slider; none: the daemon fits the
// classifier to the volume and says what it chose.
const view = { azimuth: 30, elevation: 20, zoom: 1, dragging: null, busy: false, wanted: null, custom: {} };

function renderParameters(preview) {
  const p = {
    width: 512, height: 512, azimuth_deg: view.azimuth, elevation_deg: view.elevation, zoom: view.zoom,
    colour: $('view-colour').value, shading: $('view-shading').checked,
    attenuation: $('view-attenuation').checked, preview, ...view.custom,
  };
  if (!p.classifier_json) p.classifier = $('view-classifier').value;  // the daemon takes one of them
  return p;
}

// The sliders show the classifier in use (the daemon's reply says which: the fitted one until
// the user moves a slider). A moved slider changes that classifier and sends all of it as
// classifier_json, so what the sliders do not show (colours, the exponent) stays as fitted.
const sliders = {
  density_l_inf: ['density', 'l_inf'], density_l: ['density', 'l'], density_l_sup: ['density', 'l_sup'],
  opacity_scale: ['density', 'opacity_scale'],
  iso_value: ['surface', 'value'], iso_width: ['surface', 'width'], iso_opacity: ['surface', 'opacity'],
};

function sliderTarget(classifier, [group, key]) {
  if (group === 'surface') return classifier.levoy && classifier.levoy.surfaces && classifier.levoy.surfaces[0];
  return classifier[group];
}

function showClassifier(json, fitted) {
  view.classifier = JSON.parse(json);
  for (const [name, path] of Object.entries(sliders)) {
    const target = sliderTarget(view.classifier, path);
    if (target && target[path[1]] !== undefined) $(`p-${name}`).value = target[path[1]];
  }
  $('view-fitted').textContent = fitted ? 'fitted to the volume' : 'as set';
}

function showClassifierParameters() {
  for (const span of document.querySelectorAll('.classifier-parameters')) {
    span.hidden = span.dataset.classifier !== $('view-classifier').value;
  }
}

function moveParameter(input) {
  const path = sliders[input.id.slice(2)];
  const target = view.classifier && sliderTarget(view.classifier, path);
  if (!target) return;
  target[path[1]] = Number(input.value);
  view.custom = { classifier_json: JSON.stringify(view.classifier) };
  render(true);
  clearTimeout(view.parameterTimer);
  view.parameterTimer = setTimeout(() => render(false), 300);
}

// One render in flight at a time; while one runs, only the newest wish is kept.
function render(preview) {
  if (!state.session) return;
  view.wanted = renderParameters(preview);
  if (!view.busy) renderNext();
}

async function renderNext() {
  const parameters = view.wanted;
  view.wanted = null;
  view.busy = true;
  await guarded(async () => {
    const started = performance.now();
    const reply = await api('Render', { session_id: sessionId(), parameters });
    const img = $('view-image');
    img.src = png(reply.png);
    await img.decode().catch(() => {});  // shown, not only received
    note(parameters.preview ? stats.previewRenderMs : stats.fullRenderMs, performance.now() - started);
    img.dataset.azimuth = parameters.azimuth_deg;
    img.dataset.classifier = reply.classifier_json;
    showClassifier(reply.classifier_json, reply.classifier_fitted);
    img.dataset.frames = Number(img.dataset.frames || 0) + 1;
    $('view-info').textContent = `volume v${reply.volume_version}${levelNote(reply.volume_level)} · ` +
      `${parameters.preview ? 'preview' : 'full'} ` +
      `${reply.width}×${reply.height} in ${reply.render_ms.toFixed(0)} ms (${(performance.now() - started).toFixed(0)} ms round trip) · ` +
      `azimuth ${view.azimuth.toFixed(0)}°, elevation ${view.elevation.toFixed(0)}°, zoom ${view.zoom.toFixed(2)}`;
  });
  view.busy = false;
  if (view.wanted) renderNext();
}

function startDrag(event) {
  view.dragging = { x: event.clientX, y: event.clientY, azimuth: view.azimuth, elevation: view.elevation };
  event.target.setPointerCapture(event.pointerId);
}

function drag(event) {
  if (!view.dragging) return;
  view.azimuth = view.dragging.azimuth + (event.clientX - view.dragging.x) * 0.5;
  view.elevation = Math.max(-89, Math.min(89, view.dragging.elevation - (event.clientY - view.dragging.y) * 0.5));
  render(true);
}

function endDrag() {
  if (!view.dragging) return;
  view.dragging = null;
  render(false);
}

function zoom(event) {
  event.preventDefault();
  view.zoom = Math.max(0.2, Math.min(8, view.zoom * (event.deltaY < 0 ? 1.1 : 1 / 1.1)));
  render(true);
  clearTimeout(view.zoomTimer);
  view.zoomTimer = setTimeout(() => render(false), 300);
}

async function exportVolume(format) {
  await guarded(async () => {
    const parts = [];
    let version = '';
    const status = await stream('Export', { session_id: sessionId(), format }, (chunk) => {
      parts.push(Uint8Array.from(atob(chunk.data), (c) => c.charCodeAt(0)));
      version = chunk.volume_version;
    });
    if (status.code !== 'OK') throw new ApiError(status.code, status.message);
    const link = document.createElement('a');
    link.href = URL.createObjectURL(new Blob(parts));
    link.download = `session-${sessionId()}-v${version}.${format === 'ome-tiff' ? 'ome.tif' : format}`;
    link.click();
    setTimeout(() => URL.revokeObjectURL(link.href), 60000);
  });
}

// ---- wiring ------------------------------------------------------------------------------------

function wire() {
  $('login-form').onsubmit = login;
  $('logout').onclick = async () => { await fetch('/api/logout', { method: 'POST' }); location.reload(); };
  for (const b of document.querySelectorAll('#tabs button')) b.onclick = () => show(b.dataset.tab);
  $('session').onchange = () => { stopPreview(); selectSession($('session').value); show(state.tab); };
  $('new-session').onsubmit = createSession;
  $('capture-one').onclick = captureOne;
  $('camera-form').onsubmit = applyCameraSettings;
  $('preview-toggle').onclick = togglePreview;
  $('seg-threshold').oninput = () => { thresholdChosen = true; $('seg-threshold-value').textContent = $('seg-threshold').value; schedulePreview(); };
  for (const id of ['seg-invert', 'seg-channel', 'seg-disk', 'seg-min']) $(id).onchange = schedulePreview;
  $('seg-index').onchange = () => { thresholdChosen = false; schedulePreview(); };
  $('seg-apply').onclick = applySegmentation;
  $('zone-index').onchange = () => guarded(openZones);
  $('zone-canvas').onclick = addZonePoint;
  $('zone-close').onclick = closeZone;
  $('zone-undo').onclick = () => { if (zones.current.length) zones.current.pop(); else zones.outlines.pop(); drawZones(); };
  $('zone-store').onclick = storeZones;
  for (const id of ['reg-index', 'reg-mode', 'reg-opacity']) $(id).onchange = () => guarded(showRegistration);
  $('reg-blink').onclick = toggleBlink;
  $('reg-accept').onclick = acceptTransform;
  document.addEventListener('keydown', nudge);
  const img = $('view-image');
  img.onpointerdown = startDrag;
  img.onpointermove = drag;
  img.onpointerup = endDrag;
  img.onpointercancel = endDrag;
  img.addEventListener('wheel', zoom, { passive: false });
  for (const id of ['view-colour', 'view-shading', 'view-attenuation']) $(id).onchange = () => render(false);
  $('view-classifier').onchange = () => { view.custom = {}; showClassifierParameters(); render(false); };
  for (const input of document.querySelectorAll('#view-parameters input')) input.oninput = () => moveParameter(input);
  $('view-fit').onclick = () => { view.custom = {}; render(false); };
  $('export-tiff').onclick = () => exportVolume('ome-tiff');
  $('export-stl').onclick = () => exportVolume('stl');
  // What a viewer may not do: shown, but disabled (the daemon refuses it anyway).
  for (const id of ['capture-one', 'preview-toggle', 'camera-apply', 'seg-apply', 'zone-store', 'reg-accept']) {
    $(id).classList.add('operator');
  }
  for (const control of document.querySelectorAll('#new-session input, #new-session button')) control.classList.add('operator');
}

wire();
fetch('/api/whoami').then(async (reply) => { if (reply.ok) await enter(await reply.json()); });
