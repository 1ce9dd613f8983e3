// mspp serve's page: draws the frames the server streams over the websocket, sends the mouse,
// the keys and the panel's controls back. Plain JavaScript, no build step, no dependencies.
//
// Protocol (mspp/serve/server.py): the server sends "hello" (frame size, controls), "state"
// (the controls' values after a set), "error" (text) and binary frames: a 4-byte big-endian
// header length, a JSON header, a JPEG (while dragging) or PNG (still) image. The page
// acknowledges each frame once drawn; the server sends at most two unacknowledged frames.
// Every input message carries a number (seq); a frame's header names the last one it shows,
// from which the page measures latency. window.mspp holds the statistics (the tests read it).
"use strict";

(() => {
  const token = new URLSearchParams(location.search).get("token") || "";
  history.replaceState(null, "", location.pathname); // the token leaves the address bar

  const canvas = document.getElementById("view");
  const g = canvas.getContext("2d");
  const statusLine = document.getElementById("status");
  const errorLine = document.getElementById("error");
  const stats = {
    connected: false,
    closed: false,
    frames: 0,
    previews: 0,
    stills: 0,
    last: null,
    previewLatency: [], // ms from an input message to the first frame that shows it, drawn
    stillLatency: [],
    times: [], // performance.now() of each frame drawn
    errors: [],
  };
  window.mspp = stats;

  const scheme = location.protocol === "https:" ? "wss:" : "ws:";
  const ws = new WebSocket(`${scheme}//${location.host}/ws?token=${encodeURIComponent(token)}`);
  ws.binaryType = "arraybuffer";

  let seq = 0;
  let shownSeq = 0;
  const sentAt = new Map(); // seq -> performance.now()

  function send(msg) {
    if (ws.readyState === WebSocket.OPEN) ws.send(JSON.stringify(msg));
  }

  function input(msg) {
    msg.seq = ++seq;
    sentAt.set(seq, performance.now());
    send(msg);
  }

  function keep(list, value, most = 2000) {
    list.push(value);
    if (list.length > most) list.splice(0, list.length - most);
  }

  // -- frames --------------------------------------------------------------------------------

  let drawing = Promise.resolve();

  function onFrame(buffer) {
    const n = new DataView(buffer).getUint32(0);
    const header = JSON.parse(new TextDecoder().decode(new Uint8Array(buffer, 4, n)));
    const blob = new Blob([new Uint8Array(buffer, 4 + n)], { type: header.mime });
    drawing = drawing
      .then(() => createImageBitmap(blob))
      .then((bitmap) => {
        g.imageSmoothingEnabled = true;
        g.drawImage(bitmap, 0, 0, canvas.width, canvas.height);
        bitmap.close();
        drawn(header, performance.now());
        send({ type: "ack", id: header.id });
      })
      .catch((err) => keep(stats.errors, String(err)));
  }

  function drawn(header, now) {
    stats.frames += 1;
    stats.last = header;
    header.preview ? (stats.previews += 1) : (stats.stills += 1);
    keep(stats.times, now);
    if (header.seq > shownSeq) {
      const t0 = sentAt.get(header.seq);
      if (t0 !== undefined) {
        keep(header.preview ? stats.previewLatency : stats.stillLatency, now - t0);
      }
      for (const k of sentAt.keys()) if (k <= header.seq) sentAt.delete(k);
      shownSeq = header.seq;
    }
    const recent = stats.times.filter((t) => t > now - 1000).length;
    const kind = header.preview ? `JPEG ${header.width}x${header.height}, ${recent} fps` : "PNG";
    statusLine.textContent =
      `${canvas.width}x${canvas.height} · ${kind} · render ${header.render_ms.toFixed(0)} ms`;
  }

  // -- messages ------------------------------------------------------------------------------

  const widgets = {};

  ws.onopen = () => {
    stats.connected = true;
    statusLine.textContent = "connected";
  };
  ws.onclose = (ev) => {
    stats.closed = true;
    statusLine.textContent = `disconnected (${ev.code}): reload the page`;
  };
  ws.onmessage = (ev) => {
    if (typeof ev.data !== "string") return onFrame(ev.data);
    const msg = JSON.parse(ev.data);
    if (msg.type === "hello") {
      canvas.width = msg.width;
      canvas.height = msg.height;
      document.getElementById("volume").textContent =
        msg.frames > 1 ? `${msg.volume} (1 of ${msg.frames})` : msg.volume;
      build(msg.controls);
    } else if (msg.type === "state") {
      errorLine.textContent = "";
      for (const [name, value] of Object.entries(msg.values)) widgets[name]?.show(value);
    } else if (msg.type === "error") {
      errorLine.textContent = msg.message;
      keep(stats.errors, msg.message);
    }
  };

  // -- the panel -----------------------------------------------------------------------------

  function element(tag, props = {}, children = []) {
    const el = Object.assign(document.createElement(tag), props);
    for (const c of children) el.append(c);
    return el;
  }

  function set(name, value) {
    input({ type: "set", name, value });
  }

  function slider(min, max, step, value) {
    return element("input", { type: "range", min, max, step, value });
  }

  function control(c) {
    const value = element("div", { className: "value" });
    const format = (v) => (Number.isInteger(v) ? String(v) : Number(v).toPrecision(3));
    if (c.kind === "choice") {
      const el = element("select", { id: `c-${c.name}` },
        c.choices.map((x) => element("option", { value: x, textContent: x })));
      el.onchange = () => set(c.name, el.value);
      return [el, (v) => (el.value = v)];
    }
    if (c.kind === "bool") {
      const el = element("input", { type: "checkbox", id: `c-${c.name}` });
      el.onchange = () => set(c.name, el.checked);
      return [el, (v) => (el.checked = v)];
    }
    if (c.kind === "int" || c.kind === "float") {
      const step = c.kind === "int" ? 1 : (c.max - c.min) / 100;
      const el = slider(c.min, c.max, step, c.value);
      el.id = `c-${c.name}`;
      el.oninput = () => {
        value.textContent = format(Number(el.value));
        set(c.name, Number(el.value));
      };
      return [element("div", {}, [el, value]), (v) => {
        el.value = v;
        value.textContent = format(v);
      }];
    }
    if (c.kind === "vec3") { // a direction: three sliders
      const els = [0, 1, 2].map(() => slider(-1, 1, 0.05, 0));
      const send = () => set(c.name, els.map((e) => Number(e.value)));
      els.forEach((e) => (e.oninput = send));
      return [element("div", { id: `c-${c.name}` }, [...els, value]), (v) => {
        els.forEach((e, i) => (e.value = v[i]));
        value.textContent = v.map(format).join(", ");
      }];
    }
    if (c.kind === "window") { // a named window or LO, HI
      const el = element("select", { id: `c-${c.name}` },
        ["", ...c.choices].map((x) => element("option", { value: x, textContent: x || "LO, HI" })));
      const lo = element("input", { type: "number", step: "any" });
      const hi = element("input", { type: "number", step: "any" });
      el.onchange = () => el.value && set(c.name, el.value);
      lo.onchange = hi.onchange = () => set(c.name, [Number(lo.value), Number(hi.value)]);
      return [element("div", {}, [el, element("div", { className: "pair" }, [lo, hi])]), (v) => {
        el.value = "";
        lo.value = format(v[0]);
        hi.value = format(v[1]);
      }];
    }
    return [element("span", { textContent: String(c.value) }), () => {}];
  }

  function build(controls) {
    const box = document.getElementById("controls");
    box.replaceChildren();
    for (const c of controls) {
      const [el, show] = control(c);
      show(c.value);
      widgets[c.name] = { show };
      box.append(element("label", { className: "row" },
        [element("span", { textContent: c.label }), el]));
    }
  }

  document.getElementById("reset").onclick = () => input({ type: "key", key: "r" });

  // -- mouse and keys --------------------------------------------------------------------------

  function at(e) {
    const r = canvas.getBoundingClientRect();
    return {
      x: ((e.clientX - r.left) * canvas.width) / r.width,
      y: ((e.clientY - r.top) * canvas.height) / r.height,
    };
  }

  let dragging = false;
  canvas.addEventListener("pointerdown", (e) => {
    canvas.setPointerCapture(e.pointerId);
    canvas.focus();
    dragging = true;
    input({ type: "pointer_down", button: e.button, shift: e.shiftKey,
            ctrl: e.ctrlKey || e.metaKey, ...at(e) });
    e.preventDefault();
  });
  canvas.addEventListener("pointermove", (e) => {
    if (dragging) input({ type: "pointer_move", ...at(e) });
  });
  const up = () => {
    if (!dragging) return;
    dragging = false;
    input({ type: "pointer_up" });
  };
  canvas.addEventListener("pointerup", up);
  canvas.addEventListener("pointercancel", up);
  canvas.addEventListener("contextmenu", (e) => e.preventDefault());
  canvas.addEventListener("wheel", (e) => {
    e.preventDefault();
    const px = e.deltaMode === 1 ? 33 : e.deltaMode === 2 ? 400 : 1; // lines, pages
    input({ type: "wheel", dy: e.deltaY * px });
  }, { passive: false });
  document.addEventListener("keydown", (e) => {
    if (e.target instanceof HTMLInputElement || e.target instanceof HTMLSelectElement) return;
    if (["r", "R", "ArrowLeft", "ArrowRight"].includes(e.key)) {
      input({ type: "key", key: e.key });
      e.preventDefault();
    }
  });
})();
