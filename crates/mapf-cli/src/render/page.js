// The player of `mapf render`'s page (docs/render.md): decodes the packed plan (pack.rs),
// draws the map, the agents and the violations' marks on one canvas, and runs the
// controls. The page's state is read back only through `data-t` on <body> (the timestep
// shown) and `data-view` on the canvas (CSS pixels a cell, and the map's offset).
"use strict";
(() => {
  const plan = JSON.parse(document.getElementById("plan").textContent);
  const W = plan.width, H = plan.height, N = plan.agents, LAST = plan.steps - 1;
  const COLORS = plan.colors, P = COLORS.length;
  const FREE = "#ffffff", BLOCKED = "#3c3c3c", OUTSIDE = "#e8e8e8", MARK = "#e00000";
  const $ = (id) => document.getElementById(id);
  const canvas = $("canvas"), ctx = canvas.getContext("2d");
  const slider = $("slider"), speedBox = $("speed"), playButton = $("play");

  // The map: one bit a cell, set where it is blocked.
  const blocked = new Uint8Array(W * H);
  {
    const bits = atob(plan.map);
    for (let i = 0; i < W * H; i++) blocked[i] = (bits.charCodeAt(i >> 3) >> (i & 7)) & 1;
  }

  // Every agent's positions from t = 0 to its last move, decoded from two moves a
  // character (0 wait, 1 right, 2 left, 3 down, 4 up, 5 the next jump of the list).
  const DIGITS = "0123456789abcdefghijklmnopqrstuvwxyz";
  const digit = new Int8Array(128).fill(-1);
  for (let i = 0; i < DIGITS.length; i++) digit[DIGITS.charCodeAt(i)] = i;
  const off = new Int32Array(N + 1);
  for (let a = 0; a < N; a++) off[a + 1] = off[a] + 1 + 2 * plan.moves[a].length;
  const xs = new Int32Array(off[N]), ys = new Int32Array(off[N]), len = new Int32Array(N);
  {
    const DX = [0, 1, -1, 0, 0], DY = [0, 0, 0, 1, -1], jumps = plan.jumps;
    let j = 0;
    for (let a = 0; a < N; a++) {
      let k = off[a], x = plan.first[2 * a], y = plan.first[2 * a + 1];
      xs[k] = x; ys[k] = y; k++;
      const moves = plan.moves[a];
      for (let i = 0; i < moves.length; i++) {
        const pair = digit[moves.charCodeAt(i)];
        for (const m of [(pair / 6) | 0, pair % 6]) {
          if (m === 5) { x = jumps[4 * j + 2]; y = jumps[4 * j + 3]; j++; } else { x += DX[m]; y += DY[m]; }
          xs[k] = x; ys[k] = y; k++;
        }
      }
      len[a] = k - off[a];
    }
  }
  /** The index of agent `a`'s position at timestep `t` in `xs` and `ys`. */
  const at = (a, t) => off[a] + Math.min(t, len[a] - 1);

  const marksAt = new Map();
  plan.marks.forEach((m, i) => {
    if (!marksAt.has(m.t)) marksAt.set(m.t, []);
    marksAt.get(m.t).push(i);
  });

  // The map and the goals, drawn once at `cp` pixels a cell.
  const cp = Math.max(1, Math.min(8, Math.floor(4096 / Math.max(W, H))));
  const layer = document.createElement("canvas");
  layer.width = W * cp;
  layer.height = H * cp;
  {
    const g = layer.getContext("2d");
    g.fillStyle = FREE;
    g.fillRect(0, 0, layer.width, layer.height);
    g.fillStyle = BLOCKED;
    for (let y = 0; y < H; y++) {
      for (let x = 0; x < W; x++) if (blocked[y * W + x]) g.fillRect(x * cp, y * cp, cp, cp);
    }
    const lw = Math.max(1, Math.round(cp / 8));
    g.lineWidth = lw;
    for (let a = 0; a < N; a++) {
      const x = plan.goals[2 * a] * cp, y = plan.goals[2 * a + 1] * cp;
      if (cp >= 4) {
        g.strokeStyle = COLORS[a % P];
        g.strokeRect(x + lw / 2, y + lw / 2, cp - lw, cp - lw);
      } else {
        g.globalAlpha = 0.35;
        g.fillStyle = COLORS[a % P];
        g.fillRect(x, y, cp, cp);
        g.globalAlpha = 1;
      }
    }
  }

  let now = 0; // the time shown: fractional while playing
  let playing = false, lastStamp = null, speed = Number(speedBox.value);
  let view = { s: 1, ox: 0, oy: 0 }; // CSS pixels a cell, the map's offset in CSS pixels
  let dpr = 1, hover = -1, chosen = -1, dirty = true, shownT = -1;

  function resize() {
    const box = canvas.parentElement.getBoundingClientRect();
    dpr = window.devicePixelRatio || 1;
    canvas.width = Math.max(1, Math.round(box.width * dpr));
    canvas.height = Math.max(1, Math.round(box.height * dpr));
    drawTicks();
    dirty = true;
  }

  function fit() {
    const box = canvas.getBoundingClientRect();
    const s = Math.min(box.width / W, box.height / H);
    view = { s, ox: (box.width - s * W) / 2, oy: (box.height - s * H) / 2 };
    dirty = true;
  }

  function zoomAt(factor, mx, my) {
    const s = Math.min(200, Math.max(0.05, view.s * factor));
    const k = s / view.s;
    view = { s, ox: mx - (mx - view.ox) * k, oy: my - (my - view.oy) * k };
    dirty = true;
  }

  /** Brings cell (x, y) into view at least `minS` CSS pixels a cell: as it is when it
   * is already well inside the canvas at that size, else in the middle. */
  function bringIntoView(x, y, minS) {
    const box = canvas.getBoundingClientRect();
    const sx = view.ox + (x + 0.5) * view.s, sy = view.oy + (y + 0.5) * view.s, edge = 40;
    if (view.s >= minS && sx > edge && sy > edge && sx < box.width - edge && sy < box.height - edge) return;
    const s = Math.max(view.s, minS);
    view = { s, ox: box.width / 2 - (x + 0.5) * s, oy: box.height / 2 - (y + 0.5) * s };
    dirty = true;
  }

  function drawPath(a, s) {
    const k = off[a];
    ctx.strokeStyle = COLORS[a % P];
    ctx.lineWidth = Math.max(0.15, 2 / s);
    ctx.globalAlpha = 0.9;
    ctx.beginPath();
    ctx.moveTo(xs[k] + 0.5, ys[k] + 0.5);
    for (let i = 1; i < len[a]; i++) ctx.lineTo(xs[k + i] + 0.5, ys[k + i] + 0.5);
    ctx.stroke();
    ctx.lineWidth = Math.max(0.18, 3 / s);
    ctx.beginPath();
    ctx.arc(plan.starts[2 * a] + 0.5, plan.starts[2 * a + 1] + 0.5, Math.max(0.4, 5 / s), 0, 2 * Math.PI);
    ctx.stroke();
    const g = Math.max(0.45, 6 / s);
    ctx.strokeRect(plan.goals[2 * a] + 0.5 - g, plan.goals[2 * a + 1] + 0.5 - g, 2 * g, 2 * g);
    ctx.globalAlpha = 1;
  }

  function draw() {
    ctx.setTransform(1, 0, 0, 1, 0, 0);
    ctx.fillStyle = OUTSIDE;
    ctx.fillRect(0, 0, canvas.width, canvas.height);
    const s = view.s * dpr; // device pixels a cell
    ctx.setTransform(s, 0, 0, s, view.ox * dpr, view.oy * dpr);
    ctx.imageSmoothingEnabled = false;
    ctx.drawImage(layer, 0, 0, W, H);
    const t0 = Math.floor(now), t1 = Math.min(t0 + 1, LAST), f = now - t0;
    for (const a of new Set([chosen, hover])) if (a >= 0) drawPath(a, s);
    const inset = view.s >= 3 ? 0.12 : 0, size = Math.max(1 - 2 * inset, 1 / s);
    const posX = (a) => { const p = at(a, t0), q = at(a, t1); return xs[p] + (xs[q] - xs[p]) * f; };
    const posY = (a) => { const p = at(a, t0), q = at(a, t1); return ys[p] + (ys[q] - ys[p]) * f; };
    for (let c = 0; c < P; c++) {
      ctx.beginPath();
      for (let a = c; a < N; a += P) ctx.rect(posX(a) + inset, posY(a) + inset, size, size);
      ctx.fillStyle = COLORS[c];
      ctx.fill();
    }
    const marks = marksAt.get(t0) || [];
    ctx.strokeStyle = MARK;
    ctx.lineWidth = Math.max(0.12, 3 / s);
    const r = Math.max(0.8, 8 / s);
    for (const i of marks) {
      const m = plan.marks[i];
      for (let q = 0; q < m.cells.length; q += 2) {
        ctx.beginPath();
        ctx.arc(m.cells[q] + 0.5, m.cells[q + 1] + 0.5, r, 0, 2 * Math.PI);
        ctx.stroke();
      }
      for (const a of m.agents) ctx.strokeRect(posX(a), posY(a), 1, 1);
    }
    // The id beside the agents pointed at, in screen pixels.
    ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
    ctx.font = "12px sans-serif";
    for (const a of new Set([chosen, hover])) {
      if (a < 0) continue;
      const sx = view.ox + (posX(a) + 1) * view.s + 3, sy = view.oy + posY(a) * view.s - 3;
      const text = String(a), w = ctx.measureText(text).width;
      ctx.fillStyle = "rgba(255,255,255,0.9)";
      ctx.fillRect(sx - 2, sy - 12, w + 4, 15);
      ctx.fillStyle = "#000";
      ctx.fillText(text, sx, sy);
    }
    canvas.dataset.view = `${view.s} ${view.ox} ${view.oy}`;
  }

  function drawTicks() {
    const ticks = $("ticks");
    ticks.width = ticks.clientWidth;
    ticks.height = ticks.clientHeight;
    const g = ticks.getContext("2d");
    g.fillStyle = MARK;
    for (const t of marksAt.keys()) g.fillRect(Math.round((t / Math.max(1, LAST)) * (ticks.width - 2)), 0, 2, ticks.height);
  }

  function describe(a) {
    const lastAt = at(a, LAST), arrival = plan.arrivals[a];
    const cell = (x, y) => `(${x},${y})`;
    const lines = [
      `agent ${a}`,
      `start ${cell(plan.starts[2 * a], plan.starts[2 * a + 1])}, goal ${cell(plan.goals[2 * a], plan.goals[2 * a + 1])}`,
      arrival >= 0 ? `arrives at t = ${arrival}` : `never rests on its goal: its path ends on ${cell(xs[lastAt], ys[lastAt])}`,
    ];
    const own = plan.marks.filter((m) => m.agents.includes(a)).length;
    if (own > 0) lines.push(`${own} violation${own === 1 ? "" : "s"}`);
    return lines.join("\n");
  }

  function showInfo() {
    const a = hover >= 0 ? hover : chosen;
    $("info").textContent = a >= 0 ? describe(a) : "Point at an agent to see its path; click to keep it.";
  }

  /** Refreshes the controls when the timestep shown has changed. */
  function showTime() {
    const t = Math.floor(now);
    if (t === shownT) return;
    shownT = t;
    slider.value = String(t);
    $("tlabel").textContent = `t = ${t} / ${LAST}`;
    document.body.dataset.t = String(t);
  }

  function setTime(t) {
    now = Math.max(0, Math.min(LAST, t));
    dirty = true;
  }

  function play() {
    if (now >= LAST) now = 0;
    playing = true;
    lastStamp = null;
    playButton.innerHTML = "&#10074;&#10074;";
  }

  function pause() {
    playing = false;
    playButton.innerHTML = "&#9654;";
  }

  function step(d) {
    pause();
    setTime(Math.floor(now) + d);
  }

  /** The agent on cell (x, y) at the timestep shown, or -1. */
  function agentOn(x, y) {
    const t = Math.floor(now);
    for (let a = 0; a < N; a++) {
      const k = at(a, t);
      if (xs[k] === x && ys[k] === y) return a;
    }
    return -1;
  }

  function cellUnder(e) {
    const box = canvas.getBoundingClientRect();
    return [Math.floor((e.clientX - box.left - view.ox) / view.s), Math.floor((e.clientY - box.top - view.oy) / view.s)];
  }

  function frame(stamp) {
    if (playing) {
      if (lastStamp !== null) {
        now += ((stamp - lastStamp) / 1000) * speed;
        if (now >= LAST) { now = LAST; pause(); }
      }
      lastStamp = stamp;
      dirty = true;
    }
    if (dirty) {
      dirty = false;
      draw();
      showTime();
    }
    requestAnimationFrame(frame);
  }

  // The controls.
  slider.max = String(LAST);
  for (const [id, act] of [["play", () => (playing ? pause() : play())], ["back", () => step(-1)], ["fwd", () => step(1)], ["fit", fit]]) {
    $(id).addEventListener("click", (e) => { act(); e.currentTarget.blur(); });
  }
  slider.addEventListener("input", () => { pause(); setTime(Number(slider.value)); });
  speedBox.addEventListener("change", () => { speed = Number(speedBox.value); speedBox.blur(); });
  document.addEventListener("keydown", (e) => {
    if ((e.target === slider || e.target === speedBox) && e.key.startsWith("Arrow")) return;
    const box = canvas.getBoundingClientRect();
    const keys = {
      " ": () => (playing ? pause() : play()),
      ArrowRight: () => step(e.shiftKey ? 10 : 1),
      ArrowLeft: () => step(e.shiftKey ? -10 : -1),
      Home: () => { pause(); setTime(0); },
      End: () => { pause(); setTime(LAST); },
      "+": () => zoomAt(1.25, box.width / 2, box.height / 2),
      "=": () => zoomAt(1.25, box.width / 2, box.height / 2),
      "-": () => zoomAt(0.8, box.width / 2, box.height / 2),
      0: fit,
      Escape: () => { chosen = -1; showInfo(); dirty = true; },
    };
    if (keys[e.key]) { e.preventDefault(); keys[e.key](); }
  });

  let drag = null;
  canvas.addEventListener("wheel", (e) => {
    e.preventDefault();
    const box = canvas.getBoundingClientRect();
    zoomAt(Math.exp(-e.deltaY * 0.0015), e.clientX - box.left, e.clientY - box.top);
  }, { passive: false });
  canvas.addEventListener("pointerdown", (e) => {
    drag = { x: e.clientX, y: e.clientY, ox: view.ox, oy: view.oy, moved: false };
    canvas.setPointerCapture(e.pointerId);
  });
  canvas.addEventListener("pointermove", (e) => {
    if (drag) {
      const dx = e.clientX - drag.x, dy = e.clientY - drag.y;
      if (Math.abs(dx) + Math.abs(dy) > 3) drag.moved = true;
      if (drag.moved) { view = { s: view.s, ox: drag.ox + dx, oy: drag.oy + dy }; dirty = true; }
      return;
    }
    const [x, y] = cellUnder(e), a = agentOn(x, y);
    if (a !== hover) { hover = a; showInfo(); dirty = true; }
  });
  canvas.addEventListener("pointerup", (e) => {
    if (drag && !drag.moved) {
      const [x, y] = cellUnder(e);
      chosen = agentOn(x, y);
      showInfo();
      dirty = true;
    }
    drag = null;
  });
  canvas.addEventListener("pointerleave", () => { if (!drag && hover >= 0) { hover = -1; showInfo(); dirty = true; } });

  // The side panel: what the plan is, and its violations to jump to.
  const n = plan.marks.length;
  $("summary").textContent = `${plan.name}: ${N} agents, ${plan.steps} timesteps; ` +
    (n === 0 ? "valid" : `${n} violation${n === 1 ? "" : "s"}`);
  $("markhead").textContent = `Violations (${n})`;
  $("notes").textContent = plan.notes.join("\n");
  const list = $("marks"), SHOWN = 2000;
  plan.marks.slice(0, SHOWN).forEach((m, i) => {
    const item = document.createElement("li"), button = document.createElement("button");
    button.textContent = m.text;
    button.dataset.t = String(m.t);
    button.addEventListener("click", () => {
      pause();
      setTime(m.t);
      if (m.agents.length > 0) chosen = m.agents[0];
      if (m.cells.length >= 2) bringIntoView(m.cells[0], m.cells[1], 16);
      for (const b of list.querySelectorAll("button.on")) b.classList.remove("on");
      button.classList.add("on");
      button.blur();
      showInfo();
    });
    item.appendChild(button);
    list.appendChild(item);
    if (i === SHOWN - 1 && n > SHOWN) {
      const more = document.createElement("li");
      more.textContent = `... and ${n - SHOWN} more (mapf validate lists them all)`;
      list.appendChild(more);
    }
  });
  if (n === 0) list.innerHTML = "<li>none: the plan is valid</li>";

  window.addEventListener("resize", () => { resize(); fit(); });
  resize();
  fit();
  requestAnimationFrame(frame);
})();
