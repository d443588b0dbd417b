// The browser Gamepad API as an operator (operator.kind = "gamepad"; docs/web.md, docs/vr_input.md).
//
// navigator.getGamepads() is polled 60 times a second; the first pad in the W3C "standard"
// mapping is sent as one `gamepad` message per poll: its four axes and every button's value. The
// server turns sticks, triggers, shoulders and stick presses into the two hands' planes. A page
// with no standard pad sends nothing (the hands then fade out as for a silent page); a pad that is
// unplugged sends `gamepad_release` (the hands are lost at once).

export const POLL_HZ = 60;

export function standardPad(pads) {
  for (const p of pads || []) if (p && p.connected && p.mapping === "standard") return p;
  return null;
}

export function padMessage(pad, tMs) {
  return {
    type: "gamepad", t_ms: tMs, id: String(pad.id || "").slice(0, 200), mapping: pad.mapping,
    axes: Array.from(pad.axes).slice(0, 16).map((a) => Math.max(-1, Math.min(1, Number(a) || 0))),
    buttons: Array.from(pad.buttons).slice(0, 32).map((b) => Math.max(0, Math.min(1, Number(b && b.value) || 0))),
  };
}

// Polls while `enabled()`; calls send(msg) (returns false while the socket is down) and
// onState({pad, note}) for the HUD.
export class PadPoller {
  constructor(send, onState) {
    this.send = send;
    this.onState = onState;
    this.sent = 0;
    this.had = false;
    this.timer = null;
  }

  start() {
    if (this.timer !== null) return;
    this.timer = setInterval(() => this.poll(), 1000 / POLL_HZ);
  }

  poll() {
    const pads = navigator.getGamepads ? navigator.getGamepads() : [];
    const pad = standardPad(pads);
    if (!pad) {
      const other = Array.from(pads || []).find((p) => p && p.connected);
      if (this.had) { this.send({ type: "gamepad_release" }); this.had = false; }
      this.onState({ pad: null, note: other ? `gamepad "${other.id}" has no standard mapping` : "no gamepad: connect one and press a button" });
      return;
    }
    if (this.send(padMessage(pad, performance.now()))) { this.sent += 1; this.had = true; }
    this.onState({ pad, note: "" });
  }
}
