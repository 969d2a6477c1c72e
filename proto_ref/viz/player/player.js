/* proto-ref run player: plays a run, reference beside swarm.
 *
 * Reads the JSON in <script id="proto-player-data">, written by
 * proto_ref/viz/player/pack.py. Arrays arrive as base64 of little-endian
 * uint16 (quantised over [lo, hi], with three codes kept for +inf, -inf
 * and nan) or float32; they are decoded once, here, into Float32Arrays.
 * No network, no libraries: the page must open offline.
 */
(function () {
  "use strict";

  var Q_NAN = 65533, Q_NINF = 65534, Q_PINF = 65535, Q_TOP = 65532;

  function bytes(b64) {
    var s = atob(b64), out = new Uint8Array(s.length);
    for (var i = 0; i < s.length; i++) out[i] = s.charCodeAt(i);
    return out;
  }

  // One packed array -> {data: Float32Array, shape: [...]}
  function decode(a) {
    if (a === null || a === undefined) return null;
    var raw = bytes(a.b64), n = 1, i;
    for (i = 0; i < a.shape.length; i++) n *= a.shape[i];
    var out = new Float32Array(n);
    if (a.dtype === "f4") {
      out.set(new Float32Array(raw.buffer, 0, n));
    } else {
      var q = new Uint16Array(raw.buffer, 0, n), lo = a.lo, step = (a.hi - a.lo) / Q_TOP;
      for (i = 0; i < n; i++) {
        var v = q[i];
        out[i] = v <= Q_TOP ? lo + v * step
          : (v === Q_PINF ? Infinity : (v === Q_NINF ? -Infinity : NaN));
      }
    }
    return {data: out, shape: a.shape};
  }

  // --- colour ------------------------------------------------------------
  // viridis, sampled at 9 stops and interpolated: a perceptual scale that
  // survives grey-scale printing, as the report's PNGs use.
  var VIRIDIS = [[68, 1, 84], [71, 44, 122], [59, 81, 139], [44, 113, 142],
    [33, 144, 141], [39, 173, 129], [92, 200, 99], [170, 220, 50], [253, 231, 37]];

  function viridis(u) {
    if (!(u >= 0)) u = 0;
    if (u > 1) u = 1;
    var x = u * (VIRIDIS.length - 1), i = Math.min(Math.floor(x), VIRIDIS.length - 2),
      f = x - i, a = VIRIDIS[i], b = VIRIDIS[i + 1];
    return "rgb(" + Math.round(a[0] + f * (b[0] - a[0])) + "," +
      Math.round(a[1] + f * (b[1] - a[1])) + "," + Math.round(a[2] + f * (b[2] - a[2])) + ")";
  }

  function fmt(v) {
    if (v === null || v === undefined) return "—";
    if (isNaN(v)) return "nan";
    if (!isFinite(v)) return v > 0 ? "inf" : "-inf";
    var a = Math.abs(v);
    if (a !== 0 && (a < 1e-3 || a >= 1e5)) return v.toExponential(3);
    return (Math.round(v * 1000) / 1000).toString();
  }

  // --- the model -----------------------------------------------------------
  function Player(root, D) {
    this.root = root;
    this.D = D;
    this.R = D.rounds.length;
    this.dim = D.meta.dim;
    this.frame = 0;
    this.playing = false;
    this.pinned = null;
    this.hover = null;
    this.overlay = false;
    this.swarmPos = decode(D.swarm.pos);
    this.alive = decode(D.swarm.alive);
    this.meshPos = D.mesh ? decode(D.mesh.pos) : null;
    this.layers = D.layers.map(function (L) {
      return {name: L.name, label: L.label, kind: L.kind, width: L.width || 1,
        swarm: decode(L.swarm), mesh: decode(L.mesh), ref: decode(L.ref_at),
        derived: L.derived || null, derived_of: L.derived_of || null};
    });
    this.layer = 0;
    this._scales();
    this._build();
    this.draw();
  }

  // positions: [N, d] static or [R, N, d] moving
  Player.prototype.pos = function (P, k, i) {
    var s = P.shape, d = s[s.length - 1], n = s[s.length - 2];
    var base = (s.length === 3 ? k * n * d : 0) + i * d;
    return [P.data[base], d > 1 ? P.data[base + 1] : 0];
  };

  Player.prototype.count = function (P) { return P.shape[P.shape.length - 2]; };

  // the value of layer L at frame k, point i, on side ("swarm"|"mesh"|"ref")
  Player.prototype.val = function (L, side, k, i) {
    if (L.derived === "abs-error") {
      var a = this.val(this.layers[L.of], "swarm", k, i),
        b = this.val(this.layers[L.of], "ref", k, i);
      if (a === null || b === null) return null;
      if (a === b) return 0;   // equal infinities agree
      return Math.abs(a - b);
    }
    var A = L[side];
    if (!A) return null;
    var n = A.shape[1], w = A.shape.length === 3 ? A.shape[2] : 1;
    if (w === 1) return A.data[k * n + i];
    return [A.data[(k * n + i) * w], A.data[(k * n + i) * w + 1]];
  };

  // one colour scale per layer, shared by both panels and every round, so a
  // colour means the same value wherever and whenever it is seen
  Player.prototype._scales = function () {
    var self = this;
    this.layers.forEach(function (L, li) {
      if (L.derived) {
        for (var j = 0; j < self.layers.length; j++)
          if (self.layers[j].name === L.derived_of) L.of = j;
      }
    });
    this.layers.forEach(function (L) {
      var lo = Infinity, hi = -Infinity, mags = [];
      function scan(A) {
        if (!A) return;
        var w = A.shape.length === 3 ? A.shape[2] : 1, d = A.data;
        for (var i = 0; i < d.length; i += w) {
          if (w === 1) {
            var v = d[i];
            if (isFinite(v)) { if (v < lo) lo = v; if (v > hi) hi = v; }
          } else {
            var m = Math.hypot(d[i], d[i + 1]);
            if (isFinite(m) && m > 0) mags.push(m);
          }
        }
      }
      if (L.derived) {
        var N = self.count(self.swarmPos);
        for (var k = 0; k < self.R; k++) for (var i = 0; i < N; i++) {
          var v = self.val(L, "swarm", k, i);
          if (v !== null && isFinite(v)) { if (v < lo) lo = v; if (v > hi) hi = v; }
        }
      } else { scan(L.swarm); scan(L.mesh); scan(L.ref); }
      if (!(lo <= hi)) { lo = 0; hi = 1; }
      if (hi === lo) hi = lo + 1;
      // arrows: the 95th percentile of magnitudes sets the length, so a few
      // large forces at the walls do not shrink every other arrow to a dot
      mags.sort(function (a, b) { return a - b; });
      var mag = mags.length ? mags[Math.min(mags.length - 1, Math.floor(0.95 * mags.length))] : 1;
      L.lo = lo; L.hi = hi; L.mag = mag || 1;
    });
  };

  // --- the page --------------------------------------------------------------
  function el(tag, attrs, parent) {
    var e = document.createElement(tag);
    for (var k in attrs) {
      if (k === "text") e.textContent = attrs[k]; else e.setAttribute(k, attrs[k]);
    }
    if (parent) parent.appendChild(e);
    return e;
  }

  Player.prototype._build = function () {
    var self = this, D = this.D, r = this.root;
    var bar = el("div", {"class": "pp-bar"}, r);
    this.playBtn = el("button", {"class": "pp-play", text: "▶ play"}, bar);
    var box = el("div", {"class": "pp-sliderbox"}, bar);
    this.slider = el("input", {"class": "pp-slider", type: "range", min: 0,
      max: Math.max(this.R - 1, 0), value: 0, step: 1, "aria-label": "round"}, box);
    this._marks(box);
    this.roundLabel = el("span", {"class": "pp-round"}, bar);
    var lab = el("label", {text: " layer "}, bar);
    this.layerSel = el("select", {"class": "pp-layer"}, lab);
    this.layers.forEach(function (L, i) { el("option", {value: i, text: L.label}, self.layerSel); });
    var ov = el("label", {text: " overlay "}, bar);
    this.overlayBox = el("input", {type: "checkbox", "class": "pp-overlay"}, ov);
    this.speedSel = el("select", {"class": "pp-speed", "aria-label": "speed"}, bar);
    [["1", "1×"], ["2", "2×"], ["5", "5×"], ["0.5", "½×"]].forEach(function (s) {
      el("option", {value: s[0], text: s[1]}, self.speedSel);
    });

    var panels = el("div", {"class": "pp-panels"}, r);
    this.refBox = el("div", {"class": "pp-panel"}, panels);
    el("div", {"class": "pp-title", text: D.mesh ? "reference (continuum, fine mesh)" :
      "reference not run"}, this.refBox);
    this.refCanvas = el("canvas", {"class": "pp-ref", width: 440, height: 440}, this.refBox);
    if (!D.mesh) this.refBox.style.display = "none";
    this.swarmBox = el("div", {"class": "pp-panel"}, panels);
    this.swarmTitle = el("div", {"class": "pp-title",
      text: "swarm (" + D.meta.platform + ", " + this.count(this.swarmPos) + " devices)"},
      this.swarmBox);
    this.swarmCanvas = el("canvas", {"class": "pp-swarm", width: 440, height: 440}, this.swarmBox);
    this.legend = el("canvas", {"class": "pp-legend", width: 90, height: 440}, panels);
    this.tip = el("div", {"class": "pp-tip", role: "tooltip"}, r);
    this.tip.style.display = "none";

    var lower = el("div", {"class": "pp-lower"}, r);
    var eb = el("div", {"class": "pp-panel"}, lower);
    this.errTitle = el("div", {"class": "pp-title"}, eb);
    this.errCanvas = el("canvas", {"class": "pp-error", width: 520, height: 200}, eb);
    if (!Object.keys(D.error).length) eb.style.display = "none";
    var pb = el("div", {"class": "pp-panel"}, lower);
    this.pinTitle = el("div", {"class": "pp-title", text: "click a device to pin it"}, pb);
    this.pinCanvas = el("canvas", {"class": "pp-pin", width: 420, height: 200}, pb);
    this.pinText = el("div", {"class": "pp-pintext"}, pb);

    this.playBtn.addEventListener("click", function () { self.toggle(); });
    this.slider.addEventListener("input", function () { self.seek(+self.slider.value); });
    this.layerSel.addEventListener("change", function () {
      self.layer = +self.layerSel.value; self.draw();
    });
    this.overlayBox.addEventListener("change", function () {
      self.overlay = self.overlayBox.checked;
      self.refBox.style.display = self.overlay ? "none" : "";
      self.draw();
    });
    this.swarmCanvas.addEventListener("mousemove", function (e) { self._hover(e); });
    this.swarmCanvas.addEventListener("mouseleave", function () {
      self.hover = null; self.tip.style.display = "none"; self.draw();
    });
    this.swarmCanvas.addEventListener("click", function (e) {
      var i = self._nearest(e);
      self.pinned = (i === null || i === self.pinned) ? null : i;
      self.draw();
    });
    this.errCanvas.addEventListener("click", function (e) {
      var b = self.errCanvas.getBoundingClientRect(), u = (e.clientX - b.left - 40) / (b.width - 50);
      self.seek(Math.round(Math.max(0, Math.min(1, u)) * (self.R - 1)));
    });
    document.addEventListener("keydown", function (e) {
      if (e.target && e.target.tagName === "SELECT") return;
      if (e.key === " ") { e.preventDefault(); self.toggle(); }
      if (e.key === "ArrowRight") self.seek(Math.min(self.R - 1, self.frame + 1));
      if (e.key === "ArrowLeft") self.seek(Math.max(0, self.frame - 1));
    });
  };

  // perturbations as ticks under the slider, each a button that seeks there
  Player.prototype._marks = function (box) {
    var self = this, D = this.D;
    var strip = el("div", {"class": "pp-marks"}, box);
    strip.style.display = D.perturbations.length ? "" : "none";
    D.perturbations.forEach(function (p) {
      var k = 0;
      while (k < self.R - 1 && D.rounds[k] < p.round) k++;
      var m = el("button", {"class": "pp-mark", title: p.kind + " at round " + p.round,
        text: "▲ " + p.kind + " (" + p.round + ")"}, strip);
      m.style.left = (self.R > 1 ? 100 * k / (self.R - 1) : 0) + "%";
      m.addEventListener("click", function () { self.seek(k); });
    });
  };

  Player.prototype.toggle = function () {
    var self = this;
    this.playing = !this.playing;
    this.playBtn.textContent = this.playing ? "❚❚ pause" : "▶ play";
    if (!this.playing) return;
    if (this.frame >= this.R - 1) this.seek(0);
    var last = 0;
    function tick(ts) {
      if (!self.playing) return;
      if (ts - last > 100 / (+self.speedSel.value || 1)) {
        last = ts;
        if (self.frame >= self.R - 1) { self.toggle(); return; }
        self.seek(self.frame + 1);
      }
      requestAnimationFrame(tick);
    }
    requestAnimationFrame(tick);
  };

  Player.prototype.seek = function (k) {
    this.frame = k;
    this.slider.value = k;
    this.draw();
    if (this.hover !== null) this._showTip(this.hover);
  };

  // --- geometry --------------------------------------------------------------
  Player.prototype._view = function (canvas) {
    var lo = this.D.meta.bounds[0], hi = this.D.meta.bounds[1], pad = 14;
    var wx = (hi[0] - lo[0]) || 1, wy = this.dim > 1 ? ((hi[1] - lo[1]) || 1) : wx * 0.1;
    var s = Math.min((canvas.width - 2 * pad) / wx, (canvas.height - 2 * pad) / wy);
    var ox = (canvas.width - s * wx) / 2, oy = (canvas.height - s * wy) / 2;
    var ylo = this.dim > 1 ? lo[1] : -wy / 2;
    return {s: s, x: function (x) { return ox + (x - lo[0]) * s; },
      y: function (y) { return canvas.height - oy - (y - ylo) * s; },
      ix: function (px) { return (px - ox) / s + lo[0]; },
      iy: function (py) { return (canvas.height - oy - py) / s + ylo; }};
  };

  Player.prototype._nearest = function (e) {
    var c = this.swarmCanvas, b = c.getBoundingClientRect();
    var px = (e.clientX - b.left) * c.width / b.width, py = (e.clientY - b.top) * c.height / b.height;
    var V = this._view(c), N = this.count(this.swarmPos), best = null, bd = 12 * 12;
    for (var i = 0; i < N; i++) {
      if (!this._alive(this.frame, i)) continue;
      var p = this.pos(this.swarmPos, this.frame, i);
      var dx = V.x(p[0]) - px, dy = V.y(p[1]) - py, d = dx * dx + dy * dy;
      if (d < bd) { bd = d; best = i; }
    }
    return best;
  };

  Player.prototype._alive = function (k, i) {
    if (!this.alive) return true;
    return this.alive.data[k * this.alive.shape[1] + i] > 0.5;
  };

  // the devices within range of i now: what the swarm could hear
  Player.prototype.neighbours = function (i) {
    var k = this.frame, p = this.pos(this.swarmPos, k, i), r2 = this.D.meta.range * this.D.meta.range;
    var N = this.count(this.swarmPos), out = [];
    for (var j = 0; j < N; j++) {
      if (j === i || !this._alive(k, j)) continue;
      var q = this.pos(this.swarmPos, k, j), dx = q[0] - p[0], dy = q[1] - p[1];
      if (dx * dx + dy * dy <= r2) out.push(j);
    }
    return out;
  };

  Player.prototype._hover = function (e) {
    var i = this._nearest(e);
    this.hover = i;
    if (i === null) { this.tip.style.display = "none"; this.draw(); return; }
    var rb = this.root.getBoundingClientRect();
    this.tip.style.left = (e.clientX - rb.left + 14) + "px";
    this.tip.style.top = (e.clientY - rb.top + 14) + "px";
    this._showTip(i);
    this.draw();
  };

  Player.prototype.describe = function (i) {
    var L = this.layers[this.layer], k = this.frame, p = this.pos(this.swarmPos, k, i);
    var v = this.val(L, "swarm", k, i), rv = L.derived ? null : this.val(L, "ref", k, i);
    var lines = ["device " + i, "position (" + fmt(p[0]) + (this.dim > 1 ? ", " + fmt(p[1]) : "") + ")"];
    if (L.kind === "vector") {
      lines.push(L.label + ": (" + fmt(v[0]) + ", " + fmt(v[1]) + ")");
      if (rv) lines.push("reference there: (" + fmt(rv[0]) + ", " + fmt(rv[1]) + ")");
    } else {
      lines.push(L.label + ": " + fmt(v));
      if (rv !== null) {
        lines.push("reference there: " + fmt(rv));
        lines.push("error: " + fmt(v === rv ? 0 : v - rv));
      }
    }
    lines.push(this.neighbours(i).length + " devices in range");
    return lines;
  };

  Player.prototype._showTip = function (i) {
    this.tip.textContent = "";
    var self = this;
    this.describe(i).forEach(function (s) { el("div", {text: s}, self.tip); });
    this.tip.style.display = "block";
  };

  // --- drawing ---------------------------------------------------------------
  Player.prototype.colour = function (L, v) {
    if (v === null || isNaN(v)) return "#bbb";
    if (!isFinite(v)) return v > 0 ? "#444" : "#f4f";
    if (L.kind === "boolean") return v ? "#d62728" : "#9ecae1";
    return viridis((v - L.lo) / (L.hi - L.lo));
  };

  Player.prototype._points = function (ctx, V, P, L, side, k, size, withAlive) {
    var N = this.count(P);
    for (var i = 0; i < N; i++) {
      if (withAlive && !this._alive(k, i)) continue;
      var p = this.pos(P, k, i), x = V.x(p[0]), y = V.y(p[1]);
      var v = L ? this.val(L, side, k, i) : null;
      if (L && L.kind === "vector") {
        this._arrow(ctx, x, y, v, L, V);
        continue;
      }
      ctx.fillStyle = L ? this.colour(L, v) : "#888";
      ctx.fillRect(x - size / 2, y - size / 2, size, size);
    }
  };

  // one arrow scale per layer (its largest magnitude anywhere = 6 % of the
  // panel), shared by both panels so lengths compare
  Player.prototype._arrow = function (ctx, x, y, v, L, V) {
    if (!v || !isFinite(v[0]) || !isFinite(v[1])) return;
    var len = 26 / L.mag, m = Math.hypot(v[0], v[1]), clip = m * len > 39 ? 39 / (m * len) : 1;
    ctx.strokeStyle = clip < 1 ? "#a33" : "#333";
    ctx.beginPath();
    ctx.moveTo(x, y);
    ctx.lineTo(x + v[0] * len * clip, y - v[1] * len * clip);
    ctx.stroke();
    ctx.fillStyle = "#333";
    ctx.fillRect(x - 1, y - 1, 2, 2);
  };

  Player.prototype._frameOf = function (P, k) {
    return P && P.shape.length === 3 ? k : 0;
  };

  Player.prototype.draw = function () {
    var k = this.frame, L = this.layers[this.layer], D = this.D;
    this.roundLabel.textContent = " round " + D.rounds[k] + " / " + D.meta.last_round +
      "  (t = " + fmt(D.t[k]) + " s)";
    var sc = this.swarmCanvas, sctx = sc.getContext("2d"), V = this._view(sc);
    sctx.clearRect(0, 0, sc.width, sc.height);
    this._walls(sctx, V);
    if (this.meshPos && !this.overlay) {
      var rc = this.refCanvas, rctx = rc.getContext("2d"), RV = this._view(rc);
      rctx.clearRect(0, 0, rc.width, rc.height);
      this._walls(rctx, RV);
      this._points(rctx, RV, this.meshPos, L.derived ? null : L, "mesh", k, 3, false);
      if (L.derived) { rctx.fillStyle = "#666"; rctx.fillText("(|error| is a swarm layer)", 20, 20); }
    }
    if (this.overlay && this.meshPos && !L.derived) {
      sctx.globalAlpha = 0.35;
      this._points(sctx, V, this.meshPos, L, "mesh", k, 4, false);
      sctx.globalAlpha = 1;
    }
    if (this.pinned !== null) this._links(sctx, V, this.pinned);
    this._points(sctx, V, this.swarmPos, L, "swarm", k, 6, true);
    [this.pinned, this.hover].forEach(function (i) {
      if (i === null) return;
      var p = this.pos(this.swarmPos, k, i);
      sctx.strokeStyle = "#d00";
      sctx.lineWidth = 2;
      sctx.strokeRect(V.x(p[0]) - 6, V.y(p[1]) - 6, 12, 12);
      sctx.lineWidth = 1;
    }, this);
    this._legend(L);
    this._errorPlot();
    this._pinPlot();
    this.root.setAttribute("data-round", String(D.rounds[k]));
  };

  Player.prototype._walls = function (ctx, V) {
    var lo = this.D.meta.bounds[0], hi = this.D.meta.bounds[1];
    ctx.strokeStyle = "#ccc";
    if (this.dim > 1) ctx.strokeRect(V.x(lo[0]), V.y(hi[1]), (hi[0] - lo[0]) * V.s, (hi[1] - lo[1]) * V.s);
  };

  Player.prototype._links = function (ctx, V, i) {
    var k = this.frame, p = this.pos(this.swarmPos, k, i);
    ctx.strokeStyle = "rgba(200,0,0,0.5)";
    this.neighbours(i).forEach(function (j) {
      var q = this.pos(this.swarmPos, k, j);
      ctx.beginPath();
      ctx.moveTo(V.x(p[0]), V.y(p[1]));
      ctx.lineTo(V.x(q[0]), V.y(q[1]));
      ctx.stroke();
    }, this);
  };

  Player.prototype._legend = function (L) {
    var c = this.legend, ctx = c.getContext("2d");
    ctx.clearRect(0, 0, c.width, c.height);
    ctx.fillStyle = "#000";
    ctx.font = "11px sans-serif";
    if (L.kind === "vector") {
      ctx.fillText("arrows:", 4, 20);
      ctx.fillText("26 px = " + fmt(L.mag), 4, 36);
      ctx.fillText("(both panels;", 4, 52);
      ctx.fillText("red: clipped)", 4, 68);
      return;
    }
    if (L.kind === "boolean") {
      ctx.fillStyle = "#d62728"; ctx.fillRect(4, 20, 14, 14);
      ctx.fillStyle = "#9ecae1"; ctx.fillRect(4, 42, 14, 14);
      ctx.fillStyle = "#000"; ctx.fillText("true", 24, 31); ctx.fillText("false", 24, 53);
      return;
    }
    var top = 20, h = c.height - 90;
    for (var y = 0; y < h; y++) {
      ctx.fillStyle = viridis(1 - y / h);
      ctx.fillRect(4, top + y, 16, 1);
    }
    ctx.fillStyle = "#000";
    ctx.fillText(fmt(L.hi), 24, top + 8);
    ctx.fillText(fmt((L.hi + L.lo) / 2), 24, top + h / 2 + 4);
    ctx.fillText(fmt(L.lo), 24, top + h);
    ctx.fillStyle = "#444"; ctx.fillRect(4, top + h + 12, 14, 10);
    ctx.fillStyle = "#000"; ctx.fillText("infinite", 24, top + h + 21);
    ctx.fillStyle = "#bbb"; ctx.fillRect(4, top + h + 30, 14, 10);
    ctx.fillStyle = "#000"; ctx.fillText("none/nan", 24, top + h + 39);
  };

  // a small line plot with the current round marked and perturbations drawn
  Player.prototype._plot = function (c, series, colours, names) {
    var ctx = c.getContext("2d"), W = c.width, H = c.height, l = 40, r = 10, t = 10, b = 24;
    ctx.clearRect(0, 0, W, H);
    var lo = Infinity, hi = -Infinity;
    series.forEach(function (s) {
      s.forEach(function (v) { if (v !== null && isFinite(v)) { lo = Math.min(lo, v); hi = Math.max(hi, v); } });
    });
    if (!(lo <= hi)) { lo = 0; hi = 1; }
    if (hi === lo) { hi = lo + 1; }
    var R = this.R, X = function (k) { return l + (W - l - r) * (R > 1 ? k / (R - 1) : 0); },
      Y = function (v) { return H - b - (H - t - b) * (v - lo) / (hi - lo); };
    ctx.strokeStyle = "#999";
    ctx.strokeRect(l, t, W - l - r, H - t - b);
    ctx.fillStyle = "#000";
    ctx.font = "10px sans-serif";
    ctx.fillText(fmt(hi), 2, t + 8);
    ctx.fillText(fmt(lo), 2, H - b);
    ctx.fillText("round " + this.D.rounds[0], l, H - 8);
    ctx.fillText(String(this.D.rounds[R - 1]), W - r - 24, H - 8);
    var self = this;
    this.D.perturbations.forEach(function (p) {
      var k = self.D.rounds.indexOf(p.round);
      if (k < 0) { for (k = 0; k < R && self.D.rounds[k] < p.round; k++); }
      ctx.strokeStyle = "#e69f00";
      ctx.setLineDash([4, 3]);
      ctx.beginPath(); ctx.moveTo(X(k), t); ctx.lineTo(X(k), H - b); ctx.stroke();
      ctx.setLineDash([]);
      ctx.fillStyle = "#e69f00";
      ctx.fillText(p.kind, X(k) + 2, t + 10);
    });
    series.forEach(function (s, si) {
      ctx.strokeStyle = colours[si];
      ctx.beginPath();
      var pen = false;
      s.forEach(function (v, k) {
        if (v === null || !isFinite(v)) { pen = false; return; }
        if (pen) ctx.lineTo(X(k), Y(v)); else ctx.moveTo(X(k), Y(v));
        pen = true;
      });
      ctx.stroke();
      ctx.fillStyle = colours[si];
      ctx.fillText(names[si], l + 6 + si * 110, H - b - 4);
    });
    ctx.strokeStyle = "#d00";
    ctx.beginPath(); ctx.moveTo(X(this.frame), t); ctx.lineTo(X(this.frame), H - b); ctx.stroke();
  };

  Player.prototype._errorPlot = function () {
    var L = this.layers[this.layer], name = L.derived ? L.derived_of : L.name;
    var E = this.D.error[name];
    if (!E) {
      this.errTitle.textContent = "no error series for this layer";
      this.errCanvas.getContext("2d").clearRect(0, 0, this.errCanvas.width, this.errCanvas.height);
      return;
    }
    this.errTitle.textContent = E.label + " over rounds (click to seek)";
    this._plot(this.errCanvas, [E.values], ["#1f77b4"], [E.label]);
  };

  Player.prototype._pinPlot = function () {
    var i = this.pinned, c = this.pinCanvas;
    if (i === null) {
      this.pinTitle.textContent = "click a device to pin it";
      this.pinText.textContent = "";
      c.getContext("2d").clearRect(0, 0, c.width, c.height);
      return;
    }
    var L = this.layers[this.layer];
    this.pinTitle.textContent = "device " + i + ": " + L.label + " over rounds";
    if (L.kind === "vector") {
      this.pinText.textContent = this.describe(i).join(" · ");
      c.getContext("2d").clearRect(0, 0, c.width, c.height);
      return;
    }
    var sw = [], rf = [];
    for (var k = 0; k < this.R; k++) {
      sw.push(this.val(L, "swarm", k, i));
      rf.push(L.derived ? null : this.val(L, "ref", k, i));
    }
    this._plot(c, L.derived ? [sw] : [sw, rf], ["#1f77b4", "#2ca02c"],
      L.derived ? [L.label] : ["swarm", "reference"]);
    this.pinText.textContent = this.describe(i).join(" · ") + " · neighbours: " +
      this.neighbours(i).slice(0, 20).join(", ") + (this.neighbours(i).length > 20 ? ", …" : "");
  };

  function boot() {
    var node = document.getElementById("proto-player-data");
    var root = document.getElementById("proto-player");
    if (!node || !root) return;
    window.protoPlayer = new Player(root, JSON.parse(node.textContent));
  }

  if (document.readyState === "loading") document.addEventListener("DOMContentLoaded", boot);
  else boot();
})();
