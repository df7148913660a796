/* The gameplay viewer: plain scripts, no modules and no fetch(), so the pages work from file://.
 * Data files call VIEW.put(key, data); VIEW.load(key) injects data/<key>.js once and resolves when
 * it has run. Pages: VIEW.indexPage() (leaderboard, plots, episodes) and VIEW.episodePage(). */
(function () {
  "use strict";
  const VIEW = (window.VIEW = window.VIEW || {});
  const data = (VIEW.data = {});
  const waiting = {};
  const SVGNS = "http://www.w3.org/2000/svg";
  const PAGE_SIZE = 50;

  VIEW.put = function (key, value) {
    data[key] = value;
    (waiting[key] || []).forEach((w) => w.resolve(value));
    delete waiting[key];
  };

  VIEW.load = function (key) {
    if (key in data) return Promise.resolve(data[key]);
    return new Promise((resolve, reject) => {
      const first = !(key in waiting);
      (waiting[key] = waiting[key] || []).push({ resolve, reject });
      if (!first) return;
      const s = document.createElement("script");
      s.src = "data/" + key + ".js";
      s.onerror = () => {
        (waiting[key] || []).forEach((w) => w.reject(new Error("could not load data/" + key + ".js")));
        delete waiting[key];
      };
      document.head.appendChild(s);
    });
  };

  // ------------------------------------------------------------------ helpers
  function el(tag, attrs, parent, text) {
    const e = document.createElement(tag);
    for (const k in attrs || {}) e.setAttribute(k, attrs[k]);
    if (text !== undefined) e.textContent = text;
    if (parent) parent.appendChild(e);
    return e;
  }
  function svg(tag, attrs, parent) {
    const e = document.createElementNS(SVGNS, tag);
    for (const k in attrs || {}) e.setAttribute(k, attrs[k]);
    if (parent) parent.appendChild(e);
    return e;
  }
  function fmt(v, d) {
    if (v === null || v === undefined || Number.isNaN(v)) return "—";
    return Number(v).toFixed(d === undefined ? 2 : d);
  }
  function fmtCount(m, v) {
    // questions, steps and exchanges (DTC) of one episode are counts
    return (m === "questions" || m === "steps" || m === "dtc") && Number.isInteger(v) ? String(v) : fmt(v);
  }
  function ci(iv, td) {
    if (!iv || iv.mean === null || iv.mean === undefined) return (td.textContent = "—");
    el("b", {}, td, fmt(iv.mean));
    if (iv.lo !== null && iv.lo !== undefined) el("span", { class: "ci" }, td, " [" + fmt(iv.lo) + ", " + fmt(iv.hi) + "]");
  }
  function blindLabel(lineup) {
    // a blind guide's localizer (docs/localization.md); nothing for a sighted lineup
    return lineup.localizer ? " (blind guide: " + lineup.localizer + ")" : "";
  }
  function roomOf(house, vp) {
    return house.room[vp] >= 0 ? house.rooms[house.room[vp]].name : "unlabelled area";
  }
  function hashParams() {
    const out = {};
    location.hash
      .replace(/^#/, "")
      .split("&")
      .filter(Boolean)
      .forEach((kv) => {
        const i = kv.indexOf("=");
        out[decodeURIComponent(i < 0 ? kv : kv.slice(0, i))] = i < 0 ? "" : decodeURIComponent(kv.slice(i + 1));
      });
    return out;
  }
  function ready() {
    performance.mark("view-ready");
    VIEW.readyAt = performance.now();
    document.body.dataset.ready = "1";
  }
  function fail(err) {
    const box = document.getElementById("error");
    if (box) {
      box.hidden = false;
      box.textContent = String(err && err.message ? err.message : err);
    }
    console.error(err);
  }
  VIEW.episodeHref = function (i, vs) {
    return "episode.html#e=" + i + (vs === undefined || vs === null ? "" : "&vs=" + vs);
  };

  /* A sortable table: columns [{title, value(row), cell(row, td), num}], rows any objects. */
  function sortableTable(table, columns, getRows, opts) {
    opts = opts || {};
    const state = { col: opts.sortCol === undefined ? -1 : opts.sortCol, desc: !!opts.desc, page: 0 };
    function render() {
      table.textContent = "";
      const head = el("tr", {}, el("thead", {}, table));
      columns.forEach((c, k) => {
        const th = el("th", { "data-col": String(k), title: "sort by " + c.title }, head, c.title);
        if (c.num) th.classList.add("num");
        if (k === state.col) th.classList.add(state.desc ? "desc" : "asc");
        th.addEventListener("click", () => {
          state.desc = state.col === k ? !state.desc : !!c.num;
          state.col = k;
          state.page = 0;
          render();
        });
      });
      let rows = getRows().slice();
      if (state.col >= 0) {
        const f = columns[state.col].value;
        const sign = state.desc ? -1 : 1;
        rows.sort((a, b) => {
          const x = f(a), y = f(b);
          if (x === y) return 0;
          if (x === null || x === undefined) return 1;
          if (y === null || y === undefined) return -1;
          return (x < y ? -1 : 1) * sign;
        });
      }
      const total = rows.length;
      if (opts.paged) {
        const pages = Math.max(1, Math.ceil(total / PAGE_SIZE));
        state.page = Math.min(state.page, pages - 1);
        rows = rows.slice(state.page * PAGE_SIZE, (state.page + 1) * PAGE_SIZE);
        if (opts.onPage) opts.onPage(state.page, pages, total);
      }
      const body = el("tbody", {}, table);
      for (const r of rows) {
        const tr = el("tr", {}, body);
        for (const c of columns) {
          const td = el("td", {}, tr);
          if (c.num) td.classList.add("num");
          if (c.cell) c.cell(r, td);
          else td.textContent = c.value(r);
        }
      }
    }
    state.render = render;
    render();
    return state;
  }

  // ------------------------------------------------------------------ index page
  VIEW.indexPage = function () {
    const ix = data.index;
    if (!ix) return fail("data/index.js is missing or did not run");
    const M = ix.metrics; // [key, title, higher is better]
    const C = {};
    ix.columns.forEach((c, k) => (C[c] = k));
    document.getElementById("title").textContent = ix.title;
    document.title = ix.title + " · gameplay viewer";
    document.getElementById("subtitle").textContent =
      ix.rows.length + " episodes, " + ix.lineups.length + " lineup(s), " + ix.games.length + " games in " +
      ix.houses.length + " houses; from " + ix.source;
    document.getElementById("notes").textContent = ix.notes.join(" · ");
    if (ix.kind !== "tournament") document.getElementById("leaderboard-title").textContent = "Lineups";

    // best and worst episode (by GP) of each lineup
    const best = {}, worst = {};
    ix.rows.forEach((r, i) => {
      const l = r[C.lineup], g = r[C.gp];
      if (g === null) return;
      if (!(l in best) || g > ix.rows[best[l]][C.gp]) best[l] = i;
      if (!(l in worst) || g < ix.rows[worst[l]][C.gp]) worst[l] = i;
    });

    const fl = document.getElementById("f-lineup");
    const fs = document.getElementById("f-scenario");
    const fsu = document.getElementById("f-success");
    const fg = document.getElementById("f-game");
    ix.lineups.forEach((l, k) => el("option", { value: String(k) }, fl, l.name));
    ix.scenarios.forEach((s, k) => el("option", { value: String(k) }, fs, s));

    const lbCols = [
      { title: "rank", num: true, value: (x) => x.rank },
      {
        title: "lineup",
        value: (x) => x.l.name,
        cell: (x, td) => {
          const a = el("a", { href: "#episodes-section", class: "lineup-link", "data-lineup": x.l.name }, td, x.l.name);
          a.addEventListener("click", () => {
            fl.value = String(x.k);
            episodes.page = 0;
            episodes.render();
          });
        },
      },
      {
        title: "episodes",
        value: (x) => x.l.episodes,
        cell: (x, td) => {
          td.classList.add("links");
          // a tournament still being played (or stopped): how many of its planned episodes are here
          if (x.l.planned !== undefined && x.l.planned !== x.l.episodes)
            el("span", { class: "played", title: "episodes played of those planned" }, td, x.l.episodes + " / " + x.l.planned);
          if (x.k in best) el("a", { href: VIEW.episodeHref(best[x.k]), class: "best", "data-lineup": x.l.name, title: "its episode with the highest GP" }, td, "best");
          if (x.k in worst) el("a", { href: VIEW.episodeHref(worst[x.k]), class: "worst", "data-lineup": x.l.name, title: "its episode with the lowest GP" }, td, "worst");
        },
      },
      { title: "navigator · questioner · guide", value: (x) => [x.l.navigator, x.l.questioner, x.l.guide].filter(Boolean).join(" · ") + blindLabel(x.l) },
      { title: "asking", value: (x) => x.l.asking || (x.l.mode === "regular" ? "regular" : "—") },
      { title: "games", num: true, value: (x) => x.l.games },
    ];
    M.forEach(([m, title]) =>
      lbCols.push({
        title: title,
        num: true,
        value: (x) => (x.l.metrics[m] ? x.l.metrics[m].mean : null),
        cell: (x, td) => ci(x.l.metrics[m], td),
      })
    );
    const lbRows = ix.lineups.map((l, k) => ({ l: l, k: k, rank: k + 1 }));
    sortableTable(document.getElementById("leaderboard"), lbCols, () => lbRows, { sortCol: 0 });

    if (ix.plots.length) {
      const box = document.getElementById("plots");
      document.getElementById("plots-section").hidden = false;
      ix.plots.forEach((p) => {
        const fig = el("figure", {}, box);
        el("img", { src: "plots/" + p, alt: p, loading: "lazy" }, el("a", { href: "plots/" + p }, fig));
        el("figcaption", {}, fig, p);
      });
    }

    const g = ix.games;
    const epCols = [
      { title: "#", num: true, value: (i) => i, cell: (i, td) => el("a", { href: VIEW.episodeHref(i), class: "episode-link" }, td, String(i)) },
      { title: "lineup", value: (i) => ix.lineups[ix.rows[i][C.lineup]].name },
      { title: "scenario", value: (i) => ix.scenarios[ix.rows[i][C.scenario]] },
      { title: "game", value: (i) => g[ix.rows[i][C.game]][0] },
      { title: "house", value: (i) => ix.houses[g[ix.rows[i][C.game]][1]] },
      { title: "target", value: (i) => g[ix.rows[i][C.game]][2] },
      { title: "seed", num: true, value: (i) => ix.rows[i][C.seed] },
    ];
    M.forEach(([m, title]) =>
      epCols.push({ title: title, num: true, value: (i) => ix.rows[i][C[m]], cell: (i, td) => (td.textContent = fmtCount(m, ix.rows[i][C[m]])) })
    );
    epCols.push({ title: "end", value: (i) => ["running", "stopped", "truncated"][ix.rows[i][C.end]] });
    function filtered() {
      const L = fl.value, S = fs.value, SU = fsu.value, q = fg.value.trim().toLowerCase();
      const out = [];
      for (let i = 0; i < ix.rows.length; i++) {
        const r = ix.rows[i];
        if (L !== "" && r[C.lineup] !== +L) continue;
        if (S !== "" && r[C.scenario] !== +S) continue;
        if (SU !== "" && (r[C.sr] >= 0.5 ? "1" : "0") !== SU) continue;
        if (q) {
          const gr = g[r[C.game]];
          if ((gr[0] + " " + ix.houses[gr[1]] + " " + gr[2]).toLowerCase().indexOf(q) < 0) continue;
        }
        out.push(i);
      }
      return out;
    }
    const pageLabel = document.getElementById("page");
    const count = document.getElementById("count");
    const episodes = sortableTable(document.getElementById("episodes"), epCols, filtered, {
      paged: true,
      onPage: (p, pages, total) => {
        pageLabel.textContent = "page " + (p + 1) + " of " + pages;
        count.textContent = total + " of " + ix.rows.length + " episodes";
      },
    });
    [fl, fs, fsu].forEach((x) => x.addEventListener("change", () => ((episodes.page = 0), episodes.render())));
    fg.addEventListener("input", () => ((episodes.page = 0), episodes.render()));
    document.getElementById("page-prev").addEventListener("click", () => {
      episodes.page = Math.max(0, episodes.page - 1);
      episodes.render();
    });
    document.getElementById("page-next").addEventListener("click", () => {
      episodes.page += 1;
      episodes.render();
    });
    const h = hashParams();
    if (h.lineup !== undefined) {
      const k = ix.lineups.findIndex((l) => l.name === h.lineup);
      if (k >= 0) (fl.value = String(k)), episodes.render();
    }
    ready();
  };

  // ------------------------------------------------------------------ episode page
  function bounds(house, floor) {
    let x0 = Infinity, y0 = Infinity, x1 = -Infinity, y1 = -Infinity;
    const grow = (x, y) => ((x0 = Math.min(x0, x)), (y0 = Math.min(y0, y)), (x1 = Math.max(x1, x)), (y1 = Math.max(y1, y)));
    house.vp.forEach((v) => v[2] === floor && grow(v[0], v[1]));
    house.rooms.forEach((r) => {
      if (r.floors.indexOf(floor) < 0) return;
      if (r.rect) grow(r.rect[0], r.rect[1]), grow(r.rect[0] + r.rect[2], r.rect[1] + r.rect[3]);
      else (r.poly[String(floor)] || []).forEach((p) => grow(p[0], p[1]));
    });
    const pad = 1;
    return [x0 - pad, y0 - pad, x1 - x0 + 2 * pad, y1 - y0 + 2 * pad];
  }

  function segmentsPath(house, idx, floor) {
    // the path through viewpoint indices idx, on one floor (steps that leave or reach it included)
    let d = "";
    for (let k = 0; k + 1 < idx.length; k++) {
      const a = house.vp[idx[k]], b = house.vp[idx[k + 1]];
      if (a[2] !== floor && b[2] !== floor) continue;
      d += "M" + a[0] + " " + a[1] + "L" + b[0] + " " + b[1];
    }
    return d;
  }

  /* One episode: map (floors as tabs), transcript and metrics in `root`. */
  function Panel(root, ix, group, i, house) {
    const ep = group.episodes[String(i)];
    const lineup = ix.lineups[ep.lineup];
    const game = ix.games[group.game];
    const self = this;
    this.ep = ep;
    this.house = house;
    this.length = ep.traj.length;
    root.dataset.episode = String(i);
    const head = el("h2", {}, root);
    el("span", { class: "lineup-name" }, head, lineup.name);
    el("span", { class: "note" }, head, " · " + game[0] + " · seed " + group.seed + " · target: " + game[2]);
    const tabs = el("div", { class: "floors" }, root);
    const body = el("div", { class: "panel-body" }, root);
    const mapBox = el("div", { class: "map-box" }, body);
    const map = svg("svg", { class: "map", role: "img", "aria-label": "top-down map of " + house.name }, mapBox);
    const side = el("div", { class: "side" }, body);
    el("h3", {}, side, "Dialog");
    const list = el("ol", { class: "transcript" }, side);
    el("h3", {}, side, "Metrics");
    const mt = el("table", { class: "metrics" }, side);

    const floors = house.floors.map((_, f) => svg("g", { class: "floor", "data-floor": String(f) }, map));
    this.floor = -1;
    this.tabs = house.floors.map((name, f) => {
      const b = el("button", { type: "button", class: "tab", "data-floor": String(f) }, tabs, name);
      b.addEventListener("click", () => self.showFloor(f));
      return b;
    });
    if (house.floors.length < 2) tabs.hidden = true;
    const goalSet = new Set(group.goal);
    floors.forEach((gf, f) => {
      const rooms = svg("g", { class: "rooms" }, gf);
      house.rooms.forEach((r, k) => {
        if (r.floors.indexOf(f) < 0) return;
        const goal = r.id === group.goal_region;
        let shape, cx, cy;
        if (r.rect) {
          shape = svg("rect", { x: r.rect[0], y: r.rect[1], width: r.rect[2], height: r.rect[3] }, rooms);
          cx = r.rect[0] + r.rect[2] / 2;
          cy = r.rect[1] + r.rect[3] / 2;
        } else {
          const pts = r.poly[String(f)] || [];
          shape = svg("polygon", { points: pts.map((p) => p.join(",")).join(" ") }, rooms);
          cx = pts.reduce((s, p) => s + p[0], 0) / Math.max(pts.length, 1);
          cy = pts.reduce((s, p) => s + p[1], 0) / Math.max(pts.length, 1);
        }
        shape.setAttribute("class", "room" + (goal ? " goal-room" : ""));
        shape.setAttribute("fill", r.colour);
        shape.setAttribute("data-room", String(k));
        svg("title", {}, shape).textContent = r.name + (goal ? " (goal room)" : "");
        const t = svg("text", { x: cx, y: cy, class: "room-label" }, gf);
        t.textContent = r.name;
      });
      const edges = svg("path", { class: "edges" }, gf);
      let d = "";
      house.edges.forEach(([a, b]) => {
        const p = house.vp[a], q = house.vp[b];
        if (p[2] !== f && q[2] !== f) return;
        d += "M" + p[0] + " " + p[1] + "L" + q[0] + " " + q[1];
      });
      edges.setAttribute("d", d);
      const vps = svg("g", { class: "vps" }, gf);
      house.vp.forEach((v, k) => {
        if (v[2] !== f) return;
        let cls = "vp";
        if (goalSet.has(k)) cls += " goal";
        if (k === group.start) cls += " start";
        const c = svg("circle", { cx: v[0], cy: v[1], r: goalSet.has(k) || k === group.start ? 0.32 : 0.16, class: cls, "data-vp": house.ids[k] }, vps);
        svg("title", {}, c).textContent = house.ids[k] + (house.room[k] >= 0 ? " · " + house.rooms[house.room[k]].name : "");
      });
      svg("path", { class: "traj-all", d: segmentsPath(house, ep.traj, f) }, gf);
      svg("path", { class: "traj-done" }, gf);
      svg("path", { class: "look" }, gf);
      if (ep.beliefs) svg("g", { class: "beliefs" }, gf);
      svg("g", { class: "asks" }, gf);
    });
    this.floorGroups = floors;
    this.map = map;
    // question markers, where each question was asked
    ep.ask.forEach((p, q) => {
      const v = house.vp[ep.traj[p]];
      const m = svg("g", { class: "ask-marker", "data-pos": String(p), "data-question": String(q), transform: "translate(" + (v[0] + 0.45) + " " + (v[1] - 0.45) + ")" }, floors[v[2]].querySelector(".asks"));
      svg("circle", { r: 0.38 }, m);
      svg("text", { y: 0.02 }, m).textContent = "?";
      const u = ep.ut.find((x) => x[1] === "questioner" && x[3] === p);
      svg("title", {}, m).textContent = "question at step " + p + (u ? ": " + u[2] : "");
      m.addEventListener("click", () => VIEW.goto(p));
    });
    this.beliefs = drawBeliefs(ep, house, floors, (k, p) => {
      self.selected = k >= 0 ? k : null;
      VIEW.goto(p, true);
    });
    const located = {};
    (ep.beliefs || []).forEach((b) => b[4] >= 0 && (located[b[4]] = b));
    this.agent = svg("circle", { class: "agent", r: 0.42 });
    this.items = ep.ut.map((u, k) => {
      const li = el("li", { class: "utt " + u[1], "data-pos": String(u[3]), "data-step": String(u[0]), "data-k": String(k) }, list);
      el("span", { class: "who" }, li, (u[1] === "guide" ? "Guide" : "Questioner") + " · step " + u[0]);
      el("span", { class: "text" }, li, u[2]);
      const b = located[k];
      if (b) el("span", { class: "belief", "data-le": String(b[3]) }, li, "located the navigator at " + house.ids[b[1]] + " (" + roomOf(house, b[1]) + ") · LE " + fmt(b[3]) + " m" + (b[3] === 0 ? ", exact" : ""));
      li.addEventListener("click", () => {
        self.selected = u[1] === "guide" ? k : null;
        VIEW.goto(u[3], true);
      });
      return li;
    });
    if (!ep.ut.length) el("li", { class: "note" }, list, "no dialog in this episode");
    this.selected = null;
    const rows = [
      ["lineup", lineup.name],
      ["navigator / questioner / guide", ([lineup.navigator, lineup.questioner, lineup.guide].filter(Boolean).join(" / ") || "—") + blindLabel(lineup)],
      ["asking", lineup.asking || lineup.mode || "—"],
      ["game", game[0] + " (" + ix.houses[game[1]] + ")"],
      ["scenario set", group.scenario],
      ["seed", group.seed + " (env seed " + ep.env_seed + ")"],
      ["ended", ep.end + " after " + (ep.metrics.steps === undefined ? ep.traj.length - 1 : ep.metrics.steps) + " steps"],
      ["guide look-ahead", ep.lookahead + " steps" + (ep.exact ? "" : " (turn-based record: positions of utterances are approximate)")],
    ];
    const val = (v) => (Number.isInteger(v) ? String(v) : fmt(v, 3));
    ix.metrics.forEach(([m, title]) => ep.metrics[m] !== undefined && rows.push([title, val(ep.metrics[m])]));
    Object.keys(ep.metrics).forEach((m) => !ix.metrics.some((x) => x[0] === m) && rows.push([m, val(ep.metrics[m])]));
    rows.forEach(([k, v]) => {
      const tr = el("tr", { "data-metric": k }, mt);
      el("th", {}, tr, k);
      el("td", {}, tr, String(v));
    });
  }

  /* A blind guide's belief at each answer: a diamond at the viewpoint it believed the navigator was at
   * and a line from there to where the navigator was (on each floor either end is on). Returns
   * [{p, k, parts}]: the answer's position and transcript index, and its SVG elements. */
  function drawBeliefs(ep, house, floors, onClick) {
    return (ep.beliefs || []).map(([p, bv, av, err, k], n) => {
      const parts = [];
      const B = house.vp[bv];
      const attrs = { "data-belief": String(n), "data-pos": String(p), "data-k": String(k) };
      floors.forEach((gf, f) => {
        const d = segmentsPath(house, [bv, av], f);
        if (d) parts.push(svg("path", Object.assign({ class: "belief-line", d: d }, attrs), gf.querySelector(".beliefs")));
      });
      const m = svg("g", Object.assign({ class: "belief-marker", "data-vp": house.ids[bv], "data-actual": house.ids[av], "data-le": String(err), transform: "translate(" + B[0] + " " + B[1] + ")" }, attrs), floors[B[2]].querySelector(".beliefs"));
      svg("polygon", { points: "0,-0.62 0.62,0 0,0.62 -0.62,0" }, m);
      svg("title", {}, m).textContent =
        "step " + p + ": the guide located the navigator at " + house.ids[bv] + " (" + roomOf(house, bv) + "); it was at " +
        house.ids[av] + " (" + roomOf(house, av) + "), LE " + fmt(err) + " m";
      m.addEventListener("click", () => onClick(k, p));
      parts.push(m);
      return { p: p, k: k, parts: parts };
    });
  }

  Panel.prototype.showFloor = function (f) {
    if (f === this.floor) return;
    this.floor = f;
    this.floorGroups.forEach((g, k) => (g.style.display = k === f ? "" : "none"));
    this.tabs.forEach((b, k) => b.classList.toggle("active", k === f));
    this.map.setAttribute("viewBox", bounds(this.house, f).join(" "));
  };

  Panel.prototype.update = function (step, fromClick) {
    const ep = this.ep, house = this.house;
    const p = Math.min(step, this.length - 1);
    const vp = ep.traj[p];
    const v = house.vp[vp];
    this.showFloor(v[2]);
    const done = ep.traj.slice(0, p + 1);
    this.floorGroups.forEach((g, f) => g.querySelector(".traj-done").setAttribute("d", segmentsPath(house, done, f)));
    const a = this.agent;
    this.floorGroups[v[2]].appendChild(a);
    a.setAttribute("cx", v[0]);
    a.setAttribute("cy", v[1]);
    a.setAttribute("data-vp", house.ids[vp]);
    a.setAttribute("data-step", String(p));
    this.map.querySelectorAll(".ask-marker").forEach((m) => m.classList.toggle("future", +m.dataset.pos > p));
    // the current exchange: the utterances at the latest position <= p that has any
    let at = -1;
    ep.ut.forEach((u) => u[3] <= p && u[3] > at && (at = u[3]));
    let answer = null;
    this.items.forEach((li, k) => {
      const cur = ep.ut[k][3] === at;
      li.classList.toggle("current", cur);
      li.classList.toggle("future", ep.ut[k][3] > p);
      if (cur && ep.ut[k][1] === "guide") answer = k;
    });
    if (!fromClick || this.selected === null || ep.ut[this.selected][3] !== at) this.selected = answer;
    this.items.forEach((li, k) => li.classList.toggle("selected", k === this.selected));
    const look = this.selected !== null ? ep.look[String(this.selected)] || [] : [];
    this.floorGroups.forEach((g, f) => g.querySelector(".look").setAttribute("d", segmentsPath(house, look, f)));
    // the guide's beliefs at the answers given so far; the selected answer's stands out
    this.beliefs.forEach((b) => {
      const shown = b.p <= p;
      b.parts.forEach((e) => {
        e.style.display = shown ? "" : "none";
        e.classList.toggle("current", shown && b.k >= 0 && b.k === this.selected);
      });
    });
    const cur = this.items.find((li) => li.classList.contains("current"));
    if (cur) {
      const box = cur.parentElement;
      const top = cur.offsetTop - box.offsetTop;
      if (top < box.scrollTop || top + cur.offsetHeight > box.scrollTop + box.clientHeight) box.scrollTop = Math.max(0, top - 8);
    }
    this.where = house.ids[vp] + " (" + roomOf(house, vp) + ")";
  };

  VIEW.episodePage = function () {
    const ix = data.index;
    if (!ix) return fail("data/index.js is missing or did not run");
    const C = {};
    ix.columns.forEach((c, k) => (C[c] = k));
    const slider = document.getElementById("slider");
    const label = document.getElementById("step-label");
    const playBtn = document.getElementById("play");
    const compare = document.getElementById("compare");
    let panels = [];
    let timer = null;

    function setStep(s, fromClick) {
      const max = +slider.max;
      s = Math.max(0, Math.min(max, s));
      slider.value = String(s);
      panels.forEach((p) => p.update(s, fromClick));
      label.textContent = "step " + s + " / " + max + (panels.length === 1 ? " · at " + panels[0].where : "");
      document.body.dataset.step = String(s);
      if (s >= max) stop();
    }
    VIEW.goto = setStep;
    function stop() {
      if (timer !== null) clearInterval(timer);
      timer = null;
      playBtn.innerHTML = "&#9654; play";
    }
    function play() {
      if (timer !== null) return stop();
      if (+slider.value >= +slider.max) setStep(0);
      playBtn.innerHTML = "&#10074;&#10074; pause";
      timer = setInterval(() => setStep(+slider.value + 1), 700);
    }
    slider.addEventListener("input", () => setStep(+slider.value));
    playBtn.addEventListener("click", play);
    document.getElementById("step-prev").addEventListener("click", () => (stop(), setStep(+slider.value - 1)));
    document.getElementById("step-next").addEventListener("click", () => (stop(), setStep(+slider.value + 1)));
    document.addEventListener("keydown", (e) => {
      const t = e.target;
      if (t && (t.tagName === "SELECT" || (t.tagName === "INPUT" && t.type !== "range"))) return;
      const moves = { ArrowLeft: -1, ArrowRight: 1 };
      if (e.key in moves) setStep(+slider.value + moves[e.key]);
      else if (e.key === "Home") setStep(0);
      else if (e.key === "End") setStep(+slider.max);
      else if (e.key === " ") play();
      else return;
      e.preventDefault();
    });

    function show() {
      stop();
      const h = hashParams();
      const i = parseInt(h.e === undefined ? "0" : h.e, 10);
      if (!(i >= 0 && i < ix.rows.length)) return fail("no episode " + h.e + " here (the site has " + ix.rows.length + ")");
      const g = ix.rows[i][C.group];
      const game = ix.games[ix.rows[i][C.game]];
      VIEW.load("ep/" + g)
        .then((group) => Promise.all([group, VIEW.load("house/" + group.house)]))
        .then(([group, house]) => {
          const ids = [i];
          const vs = h.vs === undefined ? NaN : parseInt(h.vs, 10);
          if (String(vs) in group.episodes && vs !== i) ids.push(vs);
          const root = document.getElementById("panels");
          root.textContent = "";
          root.className = ids.length > 1 ? "pair" : "single";
          panels = ids.map((k, n) => new Panel(el("section", { class: "panel", id: "p" + n }, root), ix, group, k, house));
          document.getElementById("title").textContent =
            ids.map((k) => ix.lineups[group.episodes[String(k)].lineup].name).join(" vs ") + " · " + game[0] + " · seed " + group.seed;
          document.title = game[0] + " · " + ix.lineups[group.episodes[String(i)].lineup].name + " · gameplay viewer";
          compare.textContent = "";
          el("option", { value: "" }, compare, "(none)");
          Object.keys(group.episodes).forEach((k) => {
            if (+k === i) return;
            el("option", { value: k }, compare, ix.lineups[group.episodes[k].lineup].name);
          });
          compare.value = ids.length > 1 ? String(ids[1]) : "";
          document.getElementById("legend-belief").hidden = !panels.some((p) => p.ep.beliefs);
          document.getElementById("compare-box").hidden = Object.keys(group.episodes).length < 2;
          slider.max = String(Math.max.apply(null, panels.map((p) => p.length)) - 1);
          setStep(0);
          ready();
        })
        .catch(fail);
    }
    compare.addEventListener("change", () => {
      const i = hashParams().e || "0";
      location.hash = "e=" + i + (compare.value ? "&vs=" + compare.value : "");
    });
    window.addEventListener("hashchange", show);
    show();
  };
})();
