// The arm5 control panel page. Every value is checked again by the server; this page only
// shows the state and sends requests. The E-STOP button and the keys space / escape work in
// every state, controlling or view-only. The websocket and the heartbeat live in a worker
// (link.js), so that drawing the 3-D view never delays the heartbeat.
"use strict";
(function () {
  const token = document.body.dataset.token;
  const $ = (id) => document.getElementById(id);
  const deg = (r) => (r * 180) / Math.PI;
  const rad = (d) => (d * Math.PI) / 180;
  const SLIDER_MS = 50; // slider messages: at most 20 per second per slider
  const panel = { connected: false, state: null, joints: [], role: "view", errors: [], sent: 0, beats: 0 };
  window.panel = panel;
  const viewer = new MeshCat.Viewer($("scene"));
  window.viewer = viewer;
  // at most about 15 frames per second, and never more than a third of the time: the controls
  // stay responsive on a slow (software) GPU
  const render = viewer.render.bind(viewer);
  let lastRender = 0;
  let renderCost = 0;
  viewer.render = function () {
    const now = performance.now();
    if (now - lastRender < Math.max(66, 3 * renderCost)) return; // stays dirty: drawn on a later frame
    lastRender = now;
    render();
    renderCost = performance.now() - now;
  };

  const link = new Worker(`static/link.js?token=${encodeURIComponent(token)}`);
  const estopPort = document.body.dataset.estopPort; // the E-STOP socket: a server of its own
  link.postMessage({
    op: "open",
    url: `ws://${location.host}/ws?token=${encodeURIComponent(token)}`,
    estopUrl: `ws://${location.hostname}:${estopPort}/estop?token=${encodeURIComponent(token)}`,
  });
  function send(msg) {
    if (panel.connected) {
      link.postMessage({ op: "send", text: JSON.stringify(msg) });
      panel.sent++;
    }
  }
  panel.send = send;
  // the page's own timers run: the worker goes on beating (it stops when they have not for a while)
  setInterval(() => link.postMessage({ op: "alive" }), 250);

  function estop() {
    link.postMessage({ op: "estop" }); // on the E-STOP socket first, then in order on the page's
    panel.sent++;
  }
  $("estop").addEventListener("click", estop);
  document.addEventListener(
    "keydown",
    (ev) => {
      const typing = ev.target && ev.target.tagName === "INPUT" && ev.target.type === "text";
      if (ev.key === "Escape" || (ev.key === " " && !typing)) {
        ev.preventDefault();
        ev.stopPropagation();
        estop();
      }
    },
    true
  );

  link.onmessage = (ev) => {
    const m = ev.data;
    if (m.op === "open") {
      panel.connected = true;
      document.body.classList.remove("disconnected");
    } else if (m.op === "close") {
      panel.connected = false;
      document.body.classList.add("disconnected");
      $("state").textContent = "disconnected";
      $("state").className = "state ESTOP";
    } else if (m.op === "beats") {
      panel.beats = m.beats;
    } else if (m.op === "bytes") {
      viewer.handle_command_bytearray(new Uint8Array(m.data));
    } else if (m.op === "text") {
      receive(JSON.parse(m.data));
    }
  };
  function receive(msg) {
    if (msg.type === "hello") setup(msg);
    else if (msg.type === "state") update(msg);
    else if (msg.type === "error") showError(msg.message);
    else if (msg.type === "saved") $("error").textContent = `saved ${msg.program} as ${msg.file}`;
    else if (msg.type === "preview") {
      $("preview-info").textContent = `move of ${msg.duration.toFixed(2)} s to q = [${msg.q
        .map((x) => deg(x).toFixed(1))
        .join(", ")}] deg (orange ghost)`;
      $("run-preview").disabled = false;
    }
  }
  function showError(text) {
    panel.errors.push(text);
    $("error").textContent = text;
  }

  // -- why the arm stopped: a banner over the page until the next motion or a dismissal -----
  let dismissed = 0;
  $("stop-dismiss").onclick = () => {
    dismissed = panel.state && panel.state.stop ? panel.state.stop.id : dismissed;
    $("stop-banner").hidden = true;
  };
  function showStop(stop) {
    const banner = $("stop-banner");
    if (!stop || stop.id === dismissed) {
      banner.hidden = true;
      return;
    }
    banner.hidden = false;
    banner.className = `stop-banner ${stop.kind}`;
    const when = new Date(stop.time * 1000).toLocaleTimeString();
    $("stop-reason").textContent = `${stop.kind === "estop" ? "E-STOP" : "Motion stopped"}: ${stop.reason} (${when})`;
  }

  // -- joints ------------------------------------------------------------------------------
  function setup(hello) {
    panel.client = hello.client;
    panel.joints = hello.joints;
    panel.pageTimeout = hello.page_timeout;
    link.postMessage({ op: "config", pageTimeoutMs: hello.page_timeout * 1000, client: hello.client });
    const box = $("joints");
    box.innerHTML = "";
    hello.joints.forEach((j, i) => {
      const row = document.createElement("div");
      row.className = "joint";
      const lo = deg(j.lower), hi = deg(j.upper);
      row.innerHTML = `<span>${j.name}</span>
        <input type="range" id="joint${i}" min="${lo}" max="${hi}" step="0.5" value="${(lo + hi) / 2}"
               title="${lo.toFixed(1)}..${hi.toFixed(1)} deg">
        <span><b id="joint${i}-cmd">-</b> / <span id="joint${i}-board">-</span>
          <small id="joint${i}-feedback" class="feedback"></small></span>`;
      box.appendChild(row);
      const input = row.querySelector("input");
      // a drag sends at most one message per SLIDER_MS, and always its last value
      let last = 0;
      let pending = null;
      const flush = () => {
        pending = null;
        last = performance.now();
        send({ type: "joint", index: i, value: rad(parseFloat(input.value)) });
      };
      input.addEventListener("input", () => {
        input.dataset.touched = String(Date.now());
        if (pending !== null) return; // the queued send takes the newest value
        const wait = SLIDER_MS - (performance.now() - last);
        if (wait <= 0) flush();
        else pending = setTimeout(flush, wait);
      });
    });
  }

  // -- buttons -----------------------------------------------------------------------------
  $("enable").onclick = () => send({ type: "enable" });
  $("disable").onclick = () => send({ type: "disable" });
  $("stop").onclick = () => send({ type: "stop" });
  $("take").onclick = () => send({ type: "take_control" });
  let speedTimer = null;
  $("speed").oninput = () => {
    $("speed-value").textContent = `${Math.round(parseFloat($("speed").value) * 100)}%`;
    if (speedTimer === null)
      speedTimer = setTimeout(() => {
        speedTimer = null;
        send({ type: "speed", value: parseFloat($("speed").value) });
      }, SLIDER_MS);
  };
  const radio = (name) => document.querySelector(`input[name=${name}]:checked`).value;
  document.querySelectorAll(".jog").forEach((b) => {
    const dir = b.dataset.dir.split(",").map(Number);
    let timer = null;
    const jog = () =>
      send({ type: "jog", direction: dir, frame: radio("frame"), mode: radio("jogmode"), step: parseFloat($("step").value) / 1000 });
    const release = () => {
      if (timer !== null) {
        clearInterval(timer);
        timer = null;
        send({ type: "jog_release" });
      }
    };
    b.addEventListener("pointerdown", (ev) => {
      ev.preventDefault();
      if (radio("jogmode") === "step") {
        jog();
        return;
      }
      jog();
      timer = setInterval(jog, 80);
    });
    b.addEventListener("pointerup", release);
    b.addEventListener("pointerleave", release);
    b.addEventListener("pointercancel", release);
    window.addEventListener("blur", release);
  });
  $("preview").onclick = () => {
    const p = ["tx", "ty", "tz"].map((id) => parseFloat($(id).value) / 1000);
    const a = $("approach").value ? $("approach").value.split(",").map(Number) : null;
    $("run-preview").disabled = true;
    send({ type: "preview", position: p, approach: a });
  };
  $("run-preview").onclick = () => {
    $("run-preview").disabled = true;
    send({ type: "run_preview" });
  };
  $("teach").onclick = () => send({ type: "teach", program: $("program-name").value, move: $("teach-move").value });
  $("save-program").onclick = () => send({ type: "save_program", name: $("program-name").value });
  $("pause").onclick = () => send({ type: "pause" });
  $("resume").onclick = () => send({ type: "resume" });

  // -- state -------------------------------------------------------------------------------
  function update(s) {
    panel.state = s;
    panel.role = s.role;
    const board = s.board;
    const name = board ? board.state : "no board";
    $("state").textContent = name;
    $("state").className = `state ${name}`;
    $("role").textContent =
      s.role === "control"
        ? `controlling (${s.clients} page${s.clients > 1 ? "s" : ""})`
        : s.controlled
          ? "view only"
          : "view only: no page controls";
    $("role").className = `role ${s.role}`;
    document.body.classList.toggle("view-only", s.role !== "control");
    $("take").style.display = s.role === "control" ? "none" : "";
    const now = Date.now();
    s.q_cmd.forEach((q, i) => {
      const input = $(`joint${i}`);
      if (!input) return;
      $(`joint${i}-cmd`).textContent = deg(q).toFixed(1);
      $(`joint${i}-board`).textContent = s.q_board ? deg(s.q_board[i]).toFixed(1) : "off";
      // servos with feedback (bus servos): load (% of the rated torque) and temperature per joint
      const fb = board && board.feedback;
      const parts = [];
      if (fb && fb.load) parts.push(`load ${(fb.load[i] * 100).toFixed(0)} %`);
      if (fb && fb.temperature) parts.push(`${fb.temperature[i].toFixed(0)} °C`);
      const fault = fb ? fb.faults.filter((f) => f.joint === panel.joints[i].name).map((f) => f.kind) : [];
      if (fault.length) parts.push(fault.join(", "));
      $(`joint${i}-feedback`).textContent = parts.join(" | ");
      const touched = parseInt(input.dataset.touched || "0", 10);
      const moving = s.motion && s.motion.kind === "target";
      if (now - touched > 1500 && !moving) input.value = deg(q).toFixed(1);
    });
    const l = s.link;
    $("link").textContent = `round trip ${l.rtt_ms.toFixed(1)} ms | retries ${l.retries} | NAKs ${l.naks} | errors ${l.errors}`;
    const m = s.motion;
    $("motion").textContent = m
      ? `${m.label}${m.step ? `: ${m.step}` : ""}${m.loops ? ` (pass ${m.loops + 1})` : ""}${m.paused ? " (paused)" : ""}`
      : "idle";
    const t = s.twin;
    $("twin").textContent = t && t.max_error !== null
      ? `tracking error (${t.source}): ${deg(t.max_error).toFixed(2)} deg now, ${deg(t.recent_max_error).toFixed(2)} deg max lately`
      : "tracking error: -";
    const col = s.collision;
    $("collision").textContent = col
      ? `refused, in collision: ${col.links.map((p) => p.join(" / ")).join(", ") || "(no details)"} (red in the view)`
      : "";
    $("progress").value = m && m.progress !== undefined ? m.progress : 0;
    const list = $("programs");
    const names = Object.keys(s.programs);
    if (list.dataset.names !== JSON.stringify(s.programs)) {
      list.dataset.names = JSON.stringify(s.programs);
      list.innerHTML = "";
      names.forEach((n) => {
        const li = document.createElement("li");
        li.textContent = `${n} (${s.programs[n]} step${s.programs[n] === 1 ? "" : "s"})`;
        const b = document.createElement("button");
        b.textContent = "Run";
        b.className = "run-program";
        b.dataset.name = n;
        b.onclick = () => send({ type: "run_program", name: n, loop: $("loop").checked });
        li.appendChild(b);
        list.appendChild(li);
      });
    }
    if (board) {
      const c = board.counters;
      $("counters").innerHTML = Object.keys(c)
        .map((k) => `<tr><td>${k.replace(/_/g, " ")}</td><td id="c-${k}">${c[k]}</td></tr>`)
        .join("") + `<tr><td>pulses (us)</td><td>${board.pulse_us.map((p) => p.toFixed(1)).join(" ")}</td></tr>`;
    }
    $("events").innerHTML = s.events.map((e) => `<li>${e.replace(/</g, "&lt;")}</li>`).join("");
    showStop(s.stop);
    showServos(s);
  }

  // -- the servos: torque margin holding the commanded pose (servo models in the description),
  // what the hardware reports (only what its capabilities say it has), faults ------------------
  const FEEDBACK = {
    measured: ["measured (deg)", (v) => deg(v).toFixed(1)],
    load: ["load (%)", (v) => (100 * v).toFixed(0)],
    temperature: ["temp. (C)", (v) => v.toFixed(0)],
    voltage: ["supply (V)", (v) => v.toFixed(1)],
    current: ["current (A)", (v) => v.toFixed(2)],
  };
  function showServos(s) {
    const m = s.margin, fb = s.feedback || {}, faults = s.faults || [];
    const cols = Object.keys(FEEDBACK).filter((k) => k in fb);
    $("servo-section").hidden = !m && cols.length === 0 && faults.length === 0;
    $("servo-note").textContent = m
      ? `(torque margin holding the commanded pose${m.payload_kg ? `, ${m.payload_kg} kg payload` : ""})`
      : "";
    const table = $("servos");
    const layout = JSON.stringify([!!m, cols, panel.joints.length]);
    if (table.dataset.layout !== layout) {
      table.dataset.layout = layout;
      const head = ["joint"].concat(m ? ["margin"] : [], cols.map((k) => FEEDBACK[k][0]));
      table.innerHTML =
        `<tr>${head.map((h) => `<th>${h}</th>`).join("")}</tr>` +
        panel.joints
          .map(
            (j, i) =>
              `<tr id="servo${i}"><td>${j.name}</td>${m ? `<td id="margin${i}" class="margin"></td>` : ""}` +
              cols.map((k) => `<td id="${k}${i}"></td>`).join("") +
              "</tr>"
          )
          .join("");
    }
    panel.joints.forEach((j, i) => {
      if (m) {
        const cell = $(`margin${i}`);
        const v = m.margins[i];
        cell.textContent = v === null ? "-" : `${(100 * v).toFixed(0)} %`;
        cell.className = `margin ${m.flags[i] || ""}`;
        cell.dataset.flag = m.flags[i] || "";
        cell.title = m.servos[i] ? `${m.servos[i]}` : "no servo model";
      }
      cols.forEach((k) => {
        const v = fb[k] ? fb[k][i] : null;
        $(`${k}${i}`).textContent = v === null || v === undefined ? "-" : FEEDBACK[k][1](v);
      });
      $(`servo${i}`).className = faults.some((f) => f.joint === j.name) ? "fault" : "";
    });
    const box = $("faults");
    box.hidden = faults.length === 0;
    box.textContent = faults.length
      ? `Servo fault: ${faults.map((f) => `${f.joint}: ${f.kind}${f.detail ? ` (${f.detail})` : ""}`).join("; ")}`
      : "";
  }
})();
