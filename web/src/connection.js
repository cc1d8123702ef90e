// The websocket to /ws: reconnects by itself, correlates replies with requests by id.
export class Connection {
  constructor({ onMessage, onState }) {
    this.onMessage = onMessage;
    this.onState = onState;
    this.nextId = 1;
    this.waiting = new Map();
    this.delay = 500;
    this.open();
  }

  open() {
    const proto = location.protocol === "https:" ? "wss" : "ws";
    const ws = new WebSocket(`${proto}://${location.host}/ws`);
    this.ws = ws;
    this.onState("connecting");
    ws.onopen = () => {
      this.delay = 500;
      this.onState("connected"); // the app says hello once the snapshot is in (main.js)
    };
    ws.onmessage = (ev) => {
      let m;
      try {
        m = JSON.parse(ev.data);
      } catch {
        return;
      }
      if ((m.type === "reply" || m.type === "error") && m.id != null && this.waiting.has(m.id)) {
        const { resolve, reject } = this.waiting.get(m.id);
        this.waiting.delete(m.id);
        (m.type === "reply" ? resolve : reject)(m);
        return;
      }
      this.onMessage(m);
    };
    ws.onclose = () => {
      for (const { reject } of this.waiting.values()) reject({ type: "error", code: "disconnected", reason: "connection lost" });
      this.waiting.clear();
      const wait = this.delay;
      this.delay = Math.min(5000, this.delay * 2);
      this.onState("reconnecting", wait);
      setTimeout(() => this.open(), wait);
    };
  }

  request(msg) {
    const id = this.nextId++;
    return new Promise((resolve, reject) => {
      if (!this.ws || this.ws.readyState !== WebSocket.OPEN) {
        reject({ type: "error", code: "disconnected", reason: "not connected" });
        return;
      }
      this.waiting.set(id, { resolve, reject });
      this.ws.send(JSON.stringify({ v: 1, id, ...msg }));
    });
  }
}
