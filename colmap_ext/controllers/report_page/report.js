const data = JSON.parse(document.getElementById('report-data').textContent);
window.reportStatus = { ready: false, drawn3d: false, views: 0, error: '' };
const page = document.getElementById('page');

function el(tag, attributes, ...children) {
  const node = document.createElement(tag);
  for (const [key, value] of Object.entries(attributes || {})) node.setAttribute(key, value);
  for (const child of children) {
    if (child === null || child === undefined) continue;
    node.append(child instanceof Node ? child : String(child));
  }
  return node;
}
function svgEl(tag, attributes) {
  const node = document.createElementNS('http://www.w3.org/2000/svg', tag);
  for (const [key, value] of Object.entries(attributes || {})) node.setAttribute(key, value);
  return node;
}
function fmt(value) {
  if (typeof value === 'number') {
    if (Number.isInteger(value)) return String(value);
    const magnitude = Math.abs(value);
    return magnitude !== 0 && (magnitude < 1e-3 || magnitude >= 1e6) ? value.toExponential(3) : value.toFixed(magnitude < 1 ? 4 : 3);
  }
  if (typeof value === 'boolean') return value ? 'yes' : 'no';
  if (value === null || value === undefined) return '';
  return String(value);
}
const isScalar = (v) => v === null || typeof v !== 'object';
// Any JSON as HTML: scalars as text, objects as key/value tables, arrays of objects as tables.
function render(value) {
  if (isScalar(value)) return document.createTextNode(fmt(value));
  if (Array.isArray(value)) {
    if (value.every(isScalar)) return document.createTextNode(value.map(fmt).join(', '));
    if (value.every((v) => v && typeof v === 'object' && !Array.isArray(v))) return tableOf(value);
    return el('ul', {}, ...value.map((v) => el('li', {}, render(v))));
  }
  return el('table', {}, ...Object.entries(value).map(([k, v]) => el('tr', {}, el('th', {}, k), el('td', {}, render(v)))));
}
function flatten(object, prefix, out) {
  for (const [key, value] of Object.entries(object)) {
    const name = prefix ? prefix + '.' + key : key;
    if (value && typeof value === 'object' && !Array.isArray(value)) flatten(value, name, out);
    else out[name] = value;
  }
  return out;
}
function tableOf(rows, highlight) {
  const flat = rows.map((row) => flatten(row, '', {}));
  const columns = [];
  for (const row of flat) for (const key of Object.keys(row)) if (!columns.includes(key)) columns.push(key);
  const table = el('table', {}, el('tr', {}, ...columns.map((c) => el('th', {}, c))));
  flat.forEach((row, i) => {
    const tr = el('tr', highlight && highlight(rows[i]) ? { class: 'result' } : {});
    for (const c of columns) tr.append(el('td', typeof row[c] === 'number' ? { class: 'num' } : {}, render(row[c] === undefined ? '' : row[c])));
    table.append(tr);
  });
  return table;
}
function section(title, id) {
  const node = el('section', { id });
  node.append(el('h2', {}, title));
  page.append(node);
  return node;
}
function bytes(base64) {
  const text = atob(base64);
  const out = new Uint8Array(text.length);
  for (let i = 0; i < text.length; ++i) out[i] = text.charCodeAt(i);
  return out;
}

const report = data.report || {};
const views = data.views || [];

// Outcome.
{
  const ok = report.success === true;
  const status = el('div', { id: 'status', class: 'status ' + (ok ? 'ok' : 'failed'), 'data-success': String(ok) });
  if (ok) status.append(el('b', {}, 'Reconstruction succeeded. '), el('span', { id: 'message' }, report.message || ''));
  else status.append(el('b', {}, 'Reconstruction failed'), ' at stage ', el('b', { id: 'failed-stage' }, report.failed_stage || '(unknown)'),
                     ': ', el('span', { id: 'failure-message' }, report.message || '(no message)'));
  page.append(status);
  const facts = {};
  facts.workspace = data.workspace;
  if (report.seconds !== undefined) facts['time, s'] = report.seconds;
  if (report.images_used) facts['images used'] = report.images_used;
  if (report.images_dropped && report.images_dropped.length) facts['images left out'] = report.images_dropped;
  if (ok && report.result_iteration !== undefined) facts['result iteration'] = report.result_iteration;
  if (ok && report.face_path) facts.face = report.face_path;
  page.append(render(facts));
}

// Warnings: report.json's and the page's own notes.
{
  const node = section('Warnings', 'warnings');
  const warnings = [];
  if (Array.isArray(report.warnings)) warnings.push(...report.warnings);
  else if (report.warnings) warnings.push(report.warnings);
  for (const dropped of report.images_dropped || []) warnings.push('image left out: ' + dropped);
  if (warnings.length) node.append(el('ul', { id: 'warning-list' }, ...warnings.map((w) => el('li', {}, render(w)))));
  else node.append(el('p', { class: 'muted' }, 'none'));
  if ((data.notes || []).length) {
    node.append(el('p', { class: 'muted' }, 'This page:'), el('ul', {}, ...data.notes.map((n) => el('li', { class: 'note' }, n))));
  }
}

// Focal length: per camera its value, where it came from and how sure it is; then its history.
{
  const node = section('Focal length', 'focal');
  const options = data.options || {};
  const given = typeof options['Camera.focal_length_px'] === 'number' && options['Camera.focal_length_px'] > 0;
  const focal = report.focal || {};
  const byImage = Object.fromEntries((focal.views || []).map((v) => [v.image, v]));
  const sources = { user: 'given (--Camera.focal_length_px or a camera file)', exif: 'EXIF',
                    estimated: 'estimated from the photos', default: 'default (no estimate)' };
  const rows = views.filter((v) => v.camera || byImage[v.name]).map((v) => {
    const f = byImage[v.name] || {};
    const value = f.focal_length_px !== undefined ? f.focal_length_px : v.camera.focal_length_px;
    const sigma = f.relative_uncertainty;
    return {
      image: v.name,
      'focal length (px)': value,
      source: sources[f.source] || f.source || (given ? sources.user : 'not recorded'),
      uncertainty: sigma > 0 ? '\u00b1' + (100 * sigma).toFixed(1) + ' % (\u00b1' + (sigma * value).toFixed(0) + ' px)' : '\u2014',
      'principal point (px)': v.camera ? v.camera.principal_point_px.map((x) => x.toFixed(1)).join(', ') : '',
      'camera model': v.camera ? v.camera.model : '',
      'size (px)': v.camera ? v.camera.width + ' \u00d7 ' + v.camera.height : '',
    };
  });
  if (rows.length) {
    node.append(el('p', {}, 'Cameras of ' + (data.cameras_path || 'the run') + '.'));
    node.append(tableOf(rows));
    if ((focal.views || []).some((v) => v.relative_uncertainty > 0.1)) {
      node.append(el('p', { class: 'note' }, 'The focal length is uncertain by more than 10 %: give it ' +
        '(--Camera.focal_length_px, or photos with EXIF) for a better face.'));
    }
  } else {
    node.append(el('p', { class: 'muted' }, 'no cameras in this run'));
  }
  if (focal.history && focal.history.length) {
    node.append(el('p', {}, 'How the estimate moved:'), el('ul', {}, ...focal.history.map((h) => el('li', {}, h))));
  }
}

// Metric scale: where the face's size came from and how sure it is; the marker per photo.
{
  const node = section('Metric scale', 'scale');
  const scale = report.scale;
  if (!scale) {
    node.append(el('p', { class: 'muted' }, 'not estimated in this run'));
  } else {
    const k = scale.interval_sigmas || 2;
    const percent = (100 * k * scale.relative_sigma).toFixed(1);
    const mm = (k * scale.sigma_mm).toFixed(1);
    const from = scale.source === 'marker'
      ? 'the ArUco marker (' + scale.reference + ', id ' + scale.marker_id + ', ' +
        (scale.method === 'single_view' ? 'one photo: its PnP depth against the chin\'s plane' : 'its corners triangulated') + ')'
      : 'the prior (the morphable model\'s spread of face sizes; reference ' + scale.reference + ')';
    node.append(el('p', {}, 'Scale ' + fmt(scale.scale) + ' from ' + from + ': face width ' +
      fmt(scale.face_width_mm) + ' mm \u00b1 ' + mm + ' mm (\u00b1' + percent + ' %, ' + k + ' sigma).'));
    if (scale.message) node.append(el('p', { class: 'note' }, scale.message));
    if (Array.isArray(scale.images)) {
      node.append(tableOf(scale.images.map((i) => ({
        image: i.image,
        marker: i.detected ? (i.used ? 'used' : 'left out: ' + i.reason) : (i.mirrored ? 'mirrored' : '\u2014'),
        'side (px)': i.side_px,
        'PnP error (px)': i.pnp_error_px,
        'reprojection error (px)': i.reprojection_error_px,
        'its own scale': i.scale,
      }))));
      node.append(el('p', {}, 'Corner reprojection error ' + fmt(scale.reprojection_error_px) + ' px (RMS).'));
    }
  }
}

// Photos with the detected and final landmarks.
{
  const node = section('Photos and landmarks', 'photos');
  node.append(el('p', { class: 'legend' },
    el('span', {}, el('span', { class: 'dot', style: 'background:#19c24a' }), 'detected (WS/landmarks)'),
    el('span', {}, el('span', { class: 'dot', style: 'background:#e8322a' }), 'final: the face\'s landmarks projected with the final cameras')));
  const box = el('div', { class: 'views' });
  node.append(box);
  for (const view of views) {
    const card = el('div', { class: 'view', 'data-name': view.name });
    const width = view.width || 100, height = view.height || 100;
    const svg = svgEl('svg', { viewBox: `0 0 ${width} ${height}` });
    if (view.image) svg.append(svgEl('image', { href: view.image, x: 0, y: 0, width, height }));
    const radius = Math.max(width, height) / 260;
    const addPoints = (flat, colour, kind) => {
      let d = '';
      for (let i = 0; i + 1 < flat.length; i += 2) d += `M${flat[i].toFixed(2)} ${flat[i + 1].toFixed(2)}h0`;
      svg.append(svgEl('path', { d, stroke: colour, 'stroke-width': 2 * radius, 'stroke-linecap': 'round', 'stroke-opacity': 0.85,
                                 class: 'landmarks ' + kind, 'data-count': flat.length / 2 }));
    };
    if (view.box) svg.append(svgEl('rect', { x: view.box[0], y: view.box[1], width: view.box[2], height: view.box[3], fill: 'none', stroke: '#19c24a', 'stroke-width': radius }));
    if (view.detected) addPoints(view.detected, '#19c24a', 'detected');
    if (view.final) addPoints(view.final, '#e8322a', 'final');
    card.append(svg);
    const facts = [view.name];
    if (view.width) facts.push(`${view.width} x ${view.height} px`);
    if (view.num_faces === 0) facts.push('no face detected');
    else if (!view.detected) facts.push('no landmarks');
    else if (view.num_faces > 1) facts.push(view.num_faces + ' faces');
    if (view.final_minus_detected_px !== undefined) facts.push('final - detected: ' + fmt(view.final_minus_detected_px) + ' px mean');
    if (!view.image) facts.push('photo not available');
    card.append(el('div', {}, facts.join(' \u00b7 ')));
    box.append(card);
  }
  if (!views.length) node.append(el('p', { class: 'muted' }, 'no photos'));
  window.reportStatus.views = views.length;
}

// The face, the fused points and the cameras in 3D.
const view3d = section('Face and cameras in 3D', 'view3d');
const caption = el('p', { class: 'muted' });
view3d.append(caption);

// Depth and confidence maps.
{
  const node = section('Depth and confidence maps', 'maps');
  const maps = data.maps || [];
  if (maps.length) {
    node.append(el('p', { class: 'muted' }, 'WS/dense/stereo, the last iteration\'s stereo. Depth: near red, far blue (2nd to 98th percentile); confidence: the sources that agree with each pixel (COLMAP\'s consistency graph), yellow = most; transparent: no depth.'));
  } else {
    node.append(el('p', { class: 'muted' }, 'no depth maps in this run'));
  }
  const box = el('div', { class: 'maps' });
  for (const map of maps) {
    const card = el('div', { class: 'map', 'data-name': map.name });
    if (map.depth) card.append(el('img', { src: map.depth, alt: 'depth ' + map.name, class: 'depth' }));
    if (map.confidence) card.append(el('img', { src: map.confidence, alt: 'confidence ' + map.name, class: 'confidence' }));
    const facts = [map.name + ' (' + map.pass + ')', map.num_valid + ' pixels with depth'];
    if (map.depth_min_mm !== undefined) facts.push(fmt(map.depth_min_mm) + ' - ' + fmt(map.depth_max_mm) + ' mm');
    if (map.max_sources !== undefined) facts.push('most sources agreeing: ' + map.max_sources);
    card.append(el('div', {}, facts.join(' \u00b7 ')));
    box.append(card);
  }
  node.append(box);
}

// Iterations.
{
  const node = section('Iterations', 'iterations');
  const rows = Array.isArray(report.iterations) ? report.iterations : [];
  if (rows.length) node.append(el('div', { class: 'scroll' }, tableOf(rows, (row) => row && row.iteration === report.result_iteration && report.success === true)));
  else node.append(el('p', { class: 'muted' }, 'no finished iteration'));
}

// Whatever else report.json holds.
{
  const known = new Set(['success', 'message', 'failed_stage', 'iterations', 'warnings', 'focal', 'scale', 'seconds', 'images_used',
                         'images_dropped', 'result_iteration', 'face_path', 'deformed_face_path']);
  const rest = Object.entries(report).filter(([key]) => !known.has(key));
  if (rest.length) {
    const node = section('More from report.json', 'more');
    for (const [key, value] of rest) node.append(el('h3', {}, key), render(value));
  }
  const node = section('Options', 'options');
  node.append(el('p', {}, 'Not at their defaults:'), render(data.options_changed || {}));
  if (data.options) node.append(el('details', {}, el('summary', {}, 'all options'), render(data.options)));
}

async function build3d() {
  const source = document.getElementById('three-module');
  if (!source) throw new Error(data.three_missing || 'three.js is not in this page');
  if (!data.mesh && !data.points && !views.some((v) => v.camera)) throw new Error('nothing to show: this run has no face, points or cameras');
  const url = URL.createObjectURL(new Blob([source.textContent], { type: 'text/javascript' }));
  const THREE = await import(url);
  URL.revokeObjectURL(url);
  const canvas = el('canvas', { id: 'canvas3d' });
  const controls = el('div', { class: 'legend' });
  view3d.append(canvas, controls);
  const renderer = new THREE.WebGLRenderer({ canvas, antialias: true, preserveDrawingBuffer: true });
  renderer.setPixelRatio(1);
  renderer.setClearColor(0xf2f2f2, 1);
  const scene = new THREE.Scene();
  scene.add(new THREE.AmbientLight(0xffffff, 0.9));
  const layers = {};
  let supportToggle = null;
  const box = new THREE.Box3();
  const linear = new Float32Array(256).map((_, v) => new THREE.Color().setRGB(v / 255, v / 255, v / 255, THREE.SRGBColorSpace).r);
  const colourAttribute = (rgb) => new THREE.BufferAttribute(Float32Array.from(rgb, (v) => linear[v]), 3);
  // A triangle mesh of the page data (vertices, faces, optional colours; MeshJson in report_page.cc).
  const meshGeometry = (mesh) => {
    const geometry = new THREE.BufferGeometry();
    geometry.setAttribute('position', new THREE.BufferAttribute(new Float32Array(bytes(mesh.vertices).buffer), 3));
    geometry.setIndex(new THREE.BufferAttribute(new Uint32Array(bytes(mesh.faces).buffer), 1));
    if (mesh.colors) geometry.setAttribute('color', colourAttribute(bytes(mesh.colors)));
    geometry.computeVertexNormals();
    return geometry;
  };
  if (data.mesh) {
    const geometry = meshGeometry(data.mesh);
    const coloured = !!data.mesh.colors;
    const material = new THREE.MeshStandardMaterial({ color: coloured ? 0xffffff : 0xd8b49c, vertexColors: coloured, roughness: 0.85, side: THREE.DoubleSide });
    layers.face = new THREE.Mesh(geometry, material);
    if (data.mesh.support_distance_mm) {
      // Measured (a fused point within Texture.support_distance_mm) in blue, the prior's in orange.
      const limit = (data.options || {})['Texture.support_distance_mm'] || 1.5;
      const distance = new Float32Array(bytes(data.mesh.support_distance_mm).buffer);
      const support = new Uint8Array(distance.length * 3);
      distance.forEach((d, i) => support.set(d >= 0 && d <= limit ? [70, 130, 220] : [235, 140, 50], 3 * i));
      const supportColours = colourAttribute(support);
      const ownColours = geometry.getAttribute('color');
      const input = el('input', { type: 'checkbox', id: 'colour-support' });
      input.addEventListener('change', () => {
        if (input.checked) geometry.setAttribute('color', supportColours);
        else if (ownColours) geometry.setAttribute('color', ownColours);
        else geometry.deleteAttribute('color');
        material.vertexColors = input.checked || !!ownColours;
        material.color.set(material.vertexColors ? 0xffffff : 0xd8b49c);
        material.needsUpdate = true;
        draw();
      });
      const measured = distance.filter((d) => d >= 0 && d <= limit).length;
      supportToggle = el('label', {}, input, ` colour by stereo support (blue: measured, within ${limit} mm of a fused point, ` +
        `${(100 * measured / distance.length).toFixed(0)} % of the vertices; orange: the model's)  `);
    }
    geometry.computeBoundingBox();
    box.union(geometry.boundingBox);
    caption.textContent = `${data.mesh.path}: ${data.mesh.num_vertices} vertices, ${data.mesh.num_faces} triangles, ${coloured ? 'its colours' : 'shaded (no colours in the file)'}`;
  }
  if (data.error_mesh) {
    // The evaluator's error mesh (eval/error_mesh.ply, already in the world frame): off at first.
    layers.error = new THREE.Mesh(meshGeometry(data.error_mesh), new THREE.MeshStandardMaterial({ color: 0xffffff, vertexColors: !!data.error_mesh.colors, roughness: 0.85, side: THREE.DoubleSide }));
    layers.error.visible = false;
    caption.textContent += ` \u00b7 error (${data.error_mesh.path}, ground truth coloured blue 0 mm to yellow): ${data.error_mesh.summary}`;
  }
  if (data.points) {
    const geometry = new THREE.BufferGeometry();
    geometry.setAttribute('position', new THREE.BufferAttribute(new Float32Array(bytes(data.points.xyz).buffer), 3));
    if (data.points.rgb) geometry.setAttribute('color', colourAttribute(bytes(data.points.rgb)));
    layers.points = new THREE.Points(geometry, new THREE.PointsMaterial({ size: 1.2, vertexColors: !!data.points.rgb, color: data.points.rgb ? 0xffffff : 0x3070c0 }));
    geometry.computeBoundingBox();
    if (!data.mesh) box.union(geometry.boundingBox);
    caption.textContent += ` \u00b7 ${data.points.path}: ${data.points.count} of ${data.points.total} points`;
  }
  const centre = box.isEmpty() ? new THREE.Vector3() : box.getCenter(new THREE.Vector3());
  const radius = box.isEmpty() ? 100 : Math.max(box.getSize(new THREE.Vector3()).length() / 2, 1);
  const cameras = views.filter((v) => v.camera);
  let eye = null;
  if (cameras.length) {
    const positions = [];
    const meanCentre = new THREE.Vector3();
    for (const view of cameras) {
      const c = view.camera, R = c.world_from_cam, f = c.focal_length_px, [cx, cy] = c.principal_point_px;
      const origin = new THREE.Vector3(...c.center_mm);
      meanCentre.add(origin);
      const depth = 0.12 * origin.distanceTo(centre);
      const world = (u, v) => {
        const x = (u - cx) / f * depth, y = (v - cy) / f * depth, z = depth;
        return new THREE.Vector3(R[0] * x + R[1] * y + R[2] * z, R[3] * x + R[4] * y + R[5] * z, R[6] * x + R[7] * y + R[8] * z).add(origin);
      };
      const corners = [world(0, 0), world(c.width, 0), world(c.width, c.height), world(0, c.height)];
      for (let i = 0; i < 4; ++i) positions.push(origin, corners[i], corners[i], corners[(i + 1) % 4]);
      positions.push(corners[0], world(c.width / 2, -0.15 * c.height), world(c.width / 2, -0.15 * c.height), corners[1]);  // "up"
    }
    const geometry = new THREE.BufferGeometry().setFromPoints(positions);
    layers.cameras = new THREE.LineSegments(geometry, new THREE.LineBasicMaterial({ color: 0x1f4fbf }));
    eye = meanCentre.divideScalar(cameras.length);
  }
  const light = new THREE.DirectionalLight(0xffffff, 1.6);
  scene.add(light);
  for (const [name, object] of Object.entries(layers)) {
    scene.add(object);
    const input = el('input', object.visible ? { type: 'checkbox', checked: '', id: 'layer-' + name } : { type: 'checkbox', id: 'layer-' + name });
    input.addEventListener('change', () => { object.visible = input.checked; draw(); });
    controls.append(el('label', {}, input, ' ' + name + '  '));
  }
  if (supportToggle) controls.append(supportToggle);
  // Orbit around the face: drag rotates, the wheel zooms; the first view looks from the cameras'
  // side, a little from above (the prior's frame: y up, z out of the face), and frames the face
  // and the cameras.
  const direction = eye ? eye.clone().sub(centre).normalize() : new THREE.Vector3(0, 0, 1);
  let yaw = Math.atan2(direction.x, direction.z);
  let pitch = Math.asin(Math.max(-1, Math.min(1, direction.y))) + (eye ? 0.3 : 0);
  const camera = new THREE.PerspectiveCamera(35, 1, 1, 10);
  const facePoints = box.isEmpty() ? [] : [0, 1, 2, 3, 4, 5, 6, 7].map((i) => new THREE.Vector3(
    i & 1 ? box.max.x : box.min.x, i & 2 ? box.max.y : box.min.y, i & 4 ? box.max.z : box.min.z));
  const cameraPoints = layers.cameras ? Array.from({ length: layers.cameras.geometry.attributes.position.count },
    (_, i) => new THREE.Vector3().fromBufferAttribute(layers.cameras.geometry.attributes.position, i)) : [];
  // The distance from the centre at which every point is inside the view, 10% to spare.
  function framing(points) {
    const aspect = Math.max(canvas.clientWidth, 1) / Math.max(canvas.clientHeight, 1);
    const tanY = Math.tan(THREE.MathUtils.degToRad(camera.fov / 2)) * 0.9, tanX = tanY * aspect;
    const back = new THREE.Vector3(Math.sin(yaw) * Math.cos(pitch), Math.sin(pitch), Math.cos(yaw) * Math.cos(pitch));
    const right = new THREE.Vector3(0, 1, 0).cross(back).normalize(), up = back.clone().cross(right);
    let needed = radius;
    for (const point of points) {
      const p = point.clone().sub(centre);
      const toward = p.dot(back);
      needed = Math.max(needed, toward + Math.abs(p.dot(right)) / tanX, toward + Math.abs(p.dot(up)) / tanY, toward + radius * 0.1);
    }
    return needed;
  }
  let distance = framing(facePoints.concat(cameraPoints));
  function draw() {
    const width = canvas.clientWidth, height = canvas.clientHeight;
    if (canvas.width !== width || canvas.height !== height) renderer.setSize(width, height, false);
    camera.aspect = width / height;
    camera.near = distance / 100;
    camera.far = distance * 20;
    camera.position.set(centre.x + distance * Math.sin(yaw) * Math.cos(pitch), centre.y + distance * Math.sin(pitch),
                        centre.z + distance * Math.cos(yaw) * Math.cos(pitch));
    camera.up.set(0, 1, 0);
    camera.lookAt(centre);
    camera.updateProjectionMatrix();
    light.position.copy(camera.position).add(new THREE.Vector3(0, distance * 0.5, 0));
    renderer.render(scene, camera);
  }
  let drag = null;
  canvas.addEventListener('pointerdown', (e) => { drag = { x: e.clientX, y: e.clientY }; canvas.setPointerCapture(e.pointerId); });
  canvas.addEventListener('pointerup', () => { drag = null; });
  canvas.addEventListener('pointermove', (e) => {
    if (!drag) return;
    yaw -= (e.clientX - drag.x) * 0.01;
    pitch = Math.max(-1.5, Math.min(1.5, pitch + (e.clientY - drag.y) * 0.01));
    drag = { x: e.clientX, y: e.clientY };
    draw();
  });
  canvas.addEventListener('wheel', (e) => { e.preventDefault(); distance *= Math.exp(e.deltaY * 0.001); draw(); }, { passive: false });
  window.addEventListener('resize', draw);
  const frameFace = el('button', { type: 'button' }, 'frame the face');
  frameFace.addEventListener('click', () => { distance = framing(facePoints); draw(); });
  const frameAll = el('button', { type: 'button' }, 'frame all');
  frameAll.addEventListener('click', () => { distance = framing(facePoints.concat(cameraPoints)); draw(); });
  controls.append(frameFace, ' ', frameAll, el('span', { class: 'muted' }, ' drag: rotate, wheel: zoom'));
  draw();
  return true;
}

build3d().then(() => { window.reportStatus.drawn3d = true; })
  .catch((error) => {
    window.reportStatus.error = String(error && error.message || error);
    view3d.append(el('p', { class: 'note', id: 'view3d-missing' }, '3D view not shown: ' + window.reportStatus.error));
  })
  .finally(() => { window.reportStatus.ready = true; });
