// Canvas drawing of the building, the fire layers and the firefighters (no library, no build step).
// Fire layers arrive as base64 bytes, one per cell in (floor, row, col) order: see firenav/dashboard/messages.py.

export const FIRE_RGB = [255, 59, 0];      // burning cells: drawn opaque in exactly this colour
export const BURNT_RGB = [74, 58, 52];
export const CELL_RGB = {                   // plan symbols (firenav.world.draw.PALETTE, darkened walls)
  '#': [46, 49, 56], '.': [236, 234, 224], 'D': [232, 176, 52], 'F': [140, 92, 52], '^': [70, 120, 220],
  'v': [30, 60, 150], 'E': [40, 185, 70], 'W': [140, 215, 245],
};
export const CREW_COLOURS = ['#4aa3ff', '#c678dd', '#2ec4b6', '#ffd166', '#ff8fab', '#8ce99a', '#ffa94d', '#74c0fc',
  '#e599f7', '#63e6be', '#ffe066', '#ffc9c9', '#a5d8ff', '#d0bfff', '#c3fae8', '#fff3bf'];

// semantic class ids of the detected layer (firenav.SEMANTIC_CLASSES)
export const DET = { wall: 1, floor: 2, marked: [4, 7, 8, 9, 10], letter: { 4: 'D', 7: 'S', 8: 'F', 9: 'P', 10: 'X' } };

export function decodeBytes(b64) {
  const s = atob(b64);
  const out = new Uint8Array(s.length);
  for (let i = 0; i < s.length; i++) out[i] = s.charCodeAt(i);
  return out;
}

function rgb(a, alpha = 1) { return `rgba(${a[0]},${a[1]},${a[2]},${alpha})`; }

// heat ramp for gas temperature (byte 0..255 = 20..850 degC): yellow at 100 degC to deep red at 600+
function heatColour(byte) {
  const t = 20 + byte * 830 / 255;
  if (t < 60) return null;
  const u = Math.min((t - 60) / 540, 1);
  const r = 255, g = Math.round(210 - 190 * u), b = Math.round(60 - 50 * u);
  return rgb([r, g, b], 0.25 + 0.35 * u);
}

export class BuildingMap {
  constructor(container) {
    this.container = container;
    this.layout = null;
    this.canvases = [];
    this.cell = 12;
    this.base = [];
    this.layers = { fire: true, heat: true, smoke: false, routes: true, tracks: true, detected: false };
    this.frame = null;
    this.flashOn = false;
  }

  setLayout(layout) {
    this.layout = layout;
    this.container.innerHTML = '';
    this.canvases = [];
    this.base = [];
    const F = layout.floors, H = layout.rows, W = layout.cols;
    // the space the floors may fill: the map column's width, and the window's height below the map's top minus the
    // legend row under it (measured, not guessed: a fixed 250 px reserve left a quarter of the width unused)
    const top = this.container.getBoundingClientRect().top + window.scrollY;
    const availW = Math.max(this.container.clientWidth || 900, 320) - 4;
    const availH = Math.max(window.innerHeight - top - 64, 240);
    let best = 4;
    for (let n = 1; n <= F; n++) {  // n floors side by side: the layout with the biggest cells wins
      const rowsOfFloors = Math.ceil(F / n);
      const s = Math.floor(Math.min((availW - 18 * n) / (n * W), (availH - 36 * rowsOfFloors) / (rowsOfFloors * H)));
      best = Math.max(best, s);
    }
    this.cell = Math.max(4, Math.min(best, 40));
    const s = this.cell;
    for (let f = 0; f < F; f++) {
      const box = document.createElement('div');
      box.className = 'floor';
      const h = document.createElement('h3');
      h.textContent = f === 0 ? 'Floor 0 (ground)' : `Floor ${f}`;
      const cv = document.createElement('canvas');
      cv.id = `floor-${f}`;
      cv.width = W * s; cv.height = H * s;
      box.append(h, cv);
      this.container.append(box);
      this.canvases.push(cv);
      const off = document.createElement('canvas');
      off.width = cv.width; off.height = cv.height;
      const g = off.getContext('2d');
      for (let r = 0; r < H; r++) {
        const row = layout.grid[f][r];
        for (let c = 0; c < W; c++) {
          g.fillStyle = rgb(CELL_RGB[row[c]] || [255, 0, 255]);
          g.fillRect(c * s, r * s, s, s);
        }
      }
      g.strokeStyle = 'rgba(0,0,0,0.06)';
      g.lineWidth = 1;
      for (let r = 0; r <= H; r++) { g.beginPath(); g.moveTo(0, r * s + 0.5); g.lineTo(W * s, r * s + 0.5); g.stroke(); }
      for (let c = 0; c <= W; c++) { g.beginPath(); g.moveTo(c * s + 0.5, 0); g.lineTo(c * s + 0.5, H * s); g.stroke(); }
      g.font = `bold ${Math.max(8, s - 3)}px sans-serif`;
      g.textAlign = 'center'; g.textBaseline = 'middle';
      for (let r = 0; r < H; r++) for (let c = 0; c < W; c++) {
        const k = layout.grid[f][r][c];
        if (k === '^' || k === 'v' || k === 'E') { g.fillStyle = '#fff'; g.fillText(k === 'E' ? 'X' : (k === '^' ? '▲' : '▼'), c * s + s / 2, r * s + s / 2 + 0.5); }
      }
      this.base.push(off);
    }
  }

  // centre of cell (f, r, c) in its floor canvas: {canvas, x, y} (CSS pixels = canvas pixels)
  cellCenter(f, r, c) { return { canvas: this.canvases[f], x: c * this.cell + this.cell / 2, y: r * this.cell + this.cell / 2 }; }

  draw(frame, colours) {
    if (!this.layout) return;
    this.frame = frame;
    const L = this.layout, F = L.floors, H = L.rows, W = L.cols, s = this.cell, per = H * W;
    const burn = decodeBytes(frame.fire.burn), heat = decodeBytes(frame.fire.heat), smoke = decodeBytes(frame.fire.smoke);
    for (let f = 0; f < F; f++) {
      const g = this.canvases[f].getContext('2d');
      g.drawImage(this.base[f], 0, 0);
      const o = f * per;
      for (let i = 0; i < per; i++) {
        const r = (i / W) | 0, c = i % W, x = c * s, y = r * s, b = burn[o + i];
        if (this.layers.heat && b !== 1) { const hc = heatColour(heat[o + i]); if (hc) { g.fillStyle = hc; g.fillRect(x, y, s, s); } }
        if (this.layers.smoke && smoke[o + i] > 3) { g.fillStyle = `rgba(90,90,96,${Math.min(0.15 + smoke[o + i] / 255, 0.75)})`; g.fillRect(x, y, s, s); }
        if (this.layers.fire && b === 2) { g.fillStyle = rgb(BURNT_RGB); g.fillRect(x, y, s, s); }
        if (this.layers.fire && b === 1) { g.fillStyle = rgb(FIRE_RGB); g.fillRect(x, y, s, s); }
      }
      // targets over the fire layers (under them they vanished), as a haloed square: black under red under white
      for (const t of L.targets) if (t[0] === f) {
        const m = Math.max(s * 0.5, 6), cx = t[2] * s + s / 2, cy = t[1] * s + s / 2;
        g.lineWidth = 5; g.strokeStyle = '#000'; g.strokeRect(cx - m, cy - m, 2 * m, 2 * m);
        g.lineWidth = 2.5; g.strokeStyle = '#fff'; g.strokeRect(cx - m, cy - m, 2 * m, 2 * m);
        g.lineWidth = 1; g.strokeStyle = '#d00000'; g.strokeRect(cx - m + 2.5, cy - m + 2.5, 2 * m - 5, 2 * m - 5);
      }
    }
    frame.firefighters.forEach((ff, k) => this.drawPerson(ff, colours[ff.id] || CREW_COLOURS[k % CREW_COLOURS.length]));
  }

  path(g, cells, f) {
    const s = this.cell;
    let on = false;
    g.beginPath();
    for (const [cf, r, c] of cells) {
      if (cf !== f) { on = false; continue; }
      const x = c * s + s / 2, y = r * s + s / 2;
      if (on) g.lineTo(x, y); else { g.moveTo(x, y); on = true; }
    }
    g.stroke();
  }

  // what the person's helmet camera mapped (firenav/dashboard/detected.py: one byte per cell, a semantic class id,
  // 255 unseen): seen floor tinted in their colour, walls outlined, doors / stairs / fire / person / exit filled
  drawDetected(g, ff, colour, f) {
    if (!this.layers.detected || !ff.detected) return;
    const L = this.layout, H = L.rows, W = L.cols, s = this.cell, o = f * H * W;
    if (!ff._det || ff._detSrc !== ff.detected) { ff._det = decodeBytes(ff.detected); ff._detSrc = ff.detected; }
    const d = ff._det, m = Math.max(1, Math.round(s * 0.18));
    for (let i = 0; i < H * W; i++) {
      const k = d[o + i];
      if (k === 255) continue;
      const x = (i % W) * s, y = ((i / W) | 0) * s;
      if (k === DET.floor) { g.globalAlpha = 0.18; g.fillStyle = colour; g.fillRect(x, y, s, s); }
      else if (k === DET.wall) { g.globalAlpha = 0.9; g.strokeStyle = colour; g.lineWidth = Math.max(1, s / 8); g.strokeRect(x + m, y + m, s - 2 * m, s - 2 * m); }
      else if (DET.marked.includes(k)) { g.globalAlpha = 0.95; g.fillStyle = colour; g.fillRect(x + m, y + m, s - 2 * m, s - 2 * m); g.fillStyle = '#000'; g.font = `bold ${Math.max(7, s - 2 * m - 2)}px sans-serif`; g.textAlign = 'center'; g.textBaseline = 'middle'; g.fillText(DET.letter[k] || '', x + s / 2, y + s / 2 + 0.5); }
    }
    g.globalAlpha = 1;
  }

  drawPerson(ff, colour) {
    const s = this.cell, gd = ff.guidance, F = this.layout.floors;
    for (let f = 0; f < F; f++) {
      const g = this.canvases[f].getContext('2d');
      g.save();
      this.drawDetected(g, ff, colour, f);
      g.lineCap = 'round'; g.lineJoin = 'round';
      if (this.layers.tracks && ff.track.length > 1) {
        g.strokeStyle = colour; g.globalAlpha = 0.45; g.lineWidth = Math.max(2, s / 5); g.setLineDash([]);
        this.path(g, ff.track, f);
      }
      if (this.layers.routes && gd && ff.outcome === null) {
        g.globalAlpha = 0.9; g.lineWidth = Math.max(2, s / 6);
        if (gd.mode === 'target' && gd.route.length) { g.strokeStyle = colour; g.setLineDash([s / 2, s / 3]); this.path(g, gd.route, f); }
        if (gd.exit_route.length) { g.strokeStyle = '#1fa84f'; g.setLineDash([s / 4, s / 4]); this.path(g, gd.exit_route, f); }
      }
      g.restore();
    }
    const p = ff.position, cm = this.layout.cell_m;
    const g = this.canvases[p.floor].getContext('2d');
    const x = p.x_m / cm * s, y = p.y_m / cm * s;
    const alert = ['mayday', 'danger', 'no route', 'low air'].includes(ff.status);
    const down = ff.outcome === 'burnt' || ff.outcome === 'incapacitated';
    // sizes in screen pixels with a floor, so a marker stays legible when cells are small (1024 x 768)
    const R = Math.max(s * 0.42, 7), ring = Math.max(p.uncertainty_m / cm * s, R + 4);
    // every outline is a black halo under a white (or alert) line: one of the two contrasts with any layer
    // beneath (fire red, burnt dark, floor light, walls dark); a red ring alone vanished on red fire
    const halo = (width, colour, dash = []) => {
      g.setLineDash(dash); g.lineWidth = width + 3; g.strokeStyle = '#000'; g.stroke();
      g.lineWidth = width; g.strokeStyle = colour; g.stroke(); g.setLineDash([]);
    };
    g.save();
    // uncertainty ring: the tracked position is never exact (firefighter-guidance.md: show an error circle)
    g.beginPath(); g.arc(x, y, ring, 0, 2 * Math.PI);
    g.fillStyle = alert ? 'rgba(255,40,40,0.18)' : 'rgba(74,163,255,0.16)'; g.fill();
    halo(1.5, alert ? (this.flashOn ? '#fff' : '#ff2d2d') : '#fff', [4, 3]);
    const d = { N: [0, -1], E: [1, 0], S: [0, 1], W: [-1, 0] }[ff.heading];
    g.beginPath(); g.moveTo(x, y); g.lineTo(x + d[0] * (R + Math.max(s * 0.4, 6)), y + d[1] * (R + Math.max(s * 0.4, 6)));
    halo(2.5, '#fff');
    g.beginPath(); g.arc(x, y, R, 0, 2 * Math.PI);
    g.fillStyle = down ? '#222' : colour; g.fill();
    halo(2, alert ? (this.flashOn ? '#fff' : '#ff2d2d') : '#fff');
    if (down) {  // a cross on the downed: readable without colour
      g.beginPath(); g.moveTo(x - R * 0.55, y - R * 0.55); g.lineTo(x + R * 0.55, y + R * 0.55);
      g.moveTo(x + R * 0.55, y - R * 0.55); g.lineTo(x - R * 0.55, y + R * 0.55);
      g.lineWidth = 2.5; g.strokeStyle = '#fff'; g.stroke();
    }
    g.font = `bold ${Math.max(12, Math.round(s * 0.8))}px sans-serif`; g.textBaseline = 'bottom';
    g.lineWidth = 4; g.strokeStyle = 'rgba(0,0,0,0.9)'; g.strokeText(ff.name, x + R * 0.9, y - R * 0.8);
    g.fillStyle = '#fff'; g.fillText(ff.name, x + R * 0.9, y - R * 0.8);
    g.restore();
  }
}

export function drawScaleBar(canvas, cellPx, cellM) {
  const g = canvas.getContext('2d');
  g.clearRect(0, 0, canvas.width, canvas.height);
  const metres = [1, 2, 5, 10, 20, 50].find(m => m * cellPx / cellM >= 60) || 50;
  const w = metres * cellPx / cellM;
  g.fillStyle = '#e8e6df'; g.strokeStyle = '#e8e6df'; g.lineWidth = 2;
  g.beginPath(); g.moveTo(8, 22); g.lineTo(8 + w, 22); g.moveTo(8, 16); g.lineTo(8, 28); g.moveTo(8 + w, 16); g.lineTo(8 + w, 28); g.stroke();
  g.font = '12px sans-serif'; g.fillText(`${metres} m`, 12 + w, 26);
}

export function legendItems() {
  return [['wall', CELL_RGB['#']], ['floor', CELL_RGB['.']], ['door', CELL_RGB.D], ['furniture', CELL_RGB.F],
    ['stairs up ▲', CELL_RGB['^']], ['stairs down ▼', CELL_RGB.v], ['exit X', CELL_RGB.E], ['window', CELL_RGB.W],
    ['fire', FIRE_RGB], ['burnt out', BURNT_RGB], ['hot gas', [255, 130, 30]], ['smoke', [90, 90, 96]],
    ['exit route (lifeline)', [31, 168, 79]], ['target', [208, 0, 0]]];
}
