// The map, behind one module: nothing else in the app imports Leaflet.
import L from "leaflet";
import "leaflet/dist/leaflet.css";

const STATE_COLORS = { idle: "#ffd23f", busy: "#2f6bff", starting: "#ff9f1c", error: "#e0201b", offline: "#9a9a9a" };
const TRAIL = 300; // positions kept per robot

export function stateColor(state) {
  return STATE_COLORS[state] || "#555";
}

export class MissionMap {
  constructor(el, { field, tiles }) {
    this.map = L.map(el, { zoomSnap: 0.25, maxZoom: 23 });
    if (field) {
      L.imageOverlay(field.image, field.bounds, { interactive: false }).addTo(this.map);
      this.map.fitBounds(field.bounds);
    } else {
      this.map.setView([0, 0], 2);
    }
    if (tiles) {
      L.tileLayer(tiles, { maxZoom: 23, maxNativeZoom: 19 }).addTo(this.map);
    }
    this.centered = Boolean(field);
    this.robots = new Map(); // name -> {dot, heading, trail, points, label}
    this.planned = new Map(); // key -> marker
    this.live = new Map(); // composite key -> marker
    this.lines = L.layerGroup().addTo(this.map);
    this.onClick = null;
    this.map.on("click", (e) => this.onClick && this.onClick(e.latlng.lat, e.latlng.lng));
  }

  // robots: [{name, state, position: {lat, lng}, pose: {yaw}}]
  setRobots(robots) {
    for (const r of robots) {
      if (!r.position) continue;
      const ll = [r.position.lat, r.position.lng];
      let m = this.robots.get(r.name);
      if (!m) {
        m = {
          trail: L.polyline([], { color: "#fff", weight: 1.5, opacity: 0.7, interactive: false }).addTo(this.map),
          heading: L.polyline([ll, ll], { color: "#111", weight: 3, interactive: false }).addTo(this.map),
          dot: L.circleMarker(ll, { radius: 8, weight: 2, color: "#111", fillOpacity: 0.95, className: "robot-marker" }).addTo(this.map),
          points: [],
        };
        m.dot.bindTooltip("", { permanent: true, direction: "right", offset: [8, 0], className: "robot-label" });
        this.robots.set(r.name, m);
      }
      m.dot.setLatLng(ll);
      m.dot.setStyle({ fillColor: stateColor(r.state) });
      m.dot.getElement()?.setAttribute("data-robot", r.name);
      m.dot.setTooltipContent(`${r.name}${r.kind ? " (" + r.kind + ")" : ""}`);
      const last = m.points[m.points.length - 1];
      if (!last || last[0] !== ll[0] || last[1] !== ll[1]) {
        m.points.push(ll);
        if (m.points.length > TRAIL) m.points.shift();
        m.trail.setLatLngs(m.points);
      }
      const yaw = r.pose && typeof r.pose.yaw === "number" ? r.pose.yaw : null;
      if (yaw !== null) {
        const d = 1.2 / 111320; // 1.2 m
        const tip = [ll[0] + Math.sin(yaw) * d, ll[1] + (Math.cos(yaw) * d) / Math.cos((ll[0] * Math.PI) / 180)];
        m.heading.setLatLngs([ll, tip]);
      }
      if (!this.centered) {
        this.map.setView(ll, 19);
        this.centered = true;
      }
    }
  }

  setBall(ball) {
    if (!ball) return;
    if (!this.ball) {
      this.ball = L.circleMarker([ball.lat, ball.lng], { radius: 5, weight: 1, color: "#000", fillColor: "#fff", fillOpacity: 1, interactive: false, className: "ball-marker" }).addTo(this.map);
    }
    this.ball.setLatLng([ball.lat, ball.lng]);
  }

  robotPosition(name) {
    const m = this.robots.get(name);
    return m ? m.dot.getLatLng() : null;
  }

  // planned: [{key, name, lat, lng}]; onMove(key, lat, lng)
  setPlanned(planned, onMove) {
    const keep = new Set(planned.map((p) => p.key));
    for (const [key, mk] of this.planned) {
      if (!keep.has(key)) {
        mk.remove();
        this.planned.delete(key);
      }
    }
    for (const p of planned) {
      let mk = this.planned.get(p.key);
      if (!mk) {
        mk = L.marker([p.lat, p.lng], { draggable: true, icon: taskIcon("#b3c", "planned-marker") }).addTo(this.map);
        mk.getElement()?.setAttribute("data-planned-marker", p.id);
        mk.bindTooltip(p.name, { permanent: true, direction: "top", offset: [0, -8], className: "task-label" });
        mk.on("dragend", () => {
          const ll = mk.getLatLng();
          onMove(p.key, ll.lat, ll.lng);
        });
        this.planned.set(p.key, mk);
      } else {
        mk.setLatLng([p.lat, p.lng]);
      }
    }
  }

  // missions: the server's mission views; robots: name -> position
  setMissions(missions) {
    const keep = new Set();
    this.lines.clearLayers();
    for (const m of missions) {
      for (const c of m.composites) {
        if (c.lat == null || c.lng == null || m.status !== "running") continue;
        const key = `${m.id}/${c.id}`;
        keep.add(key);
        let mk = this.live.get(key);
        const color = c.status === "completed" ? "#2a7d3b" : c.status === "running" ? "#2356c5" : c.status === "queued" ? "#b08900" : "#c0392b";
        if (!mk) {
          mk = L.marker([c.lat, c.lng], { icon: taskIcon(color, "task-marker"), interactive: false }).addTo(this.map);
          mk.bindTooltip(`${c.id}: ${c.name}`, { permanent: true, direction: "top", offset: [0, -8], className: "task-label" });
          this.live.set(key, mk);
        }
        mk.setIcon(taskIcon(color, "task-marker"));
        for (const t of c.tasks) {
          if (!t.robot || !["awarded", "running"].includes(t.status)) continue;
          const at = this.robotPosition(t.robot);
          if (at) {
            L.polyline([at, [c.lat, c.lng]], { color, weight: 2, dashArray: "6 5", interactive: false, className: "assign-line" }).addTo(this.lines);
          }
        }
      }
    }
    for (const [key, mk] of this.live) {
      if (!keep.has(key)) {
        mk.remove();
        this.live.delete(key);
      }
    }
  }

  assignmentLines() {
    return this.lines.getLayers().length;
  }

  // for tests and tools: the pixel of a place, relative to the map's container
  toPoint(lat, lng) {
    const p = this.map.latLngToContainerPoint([lat, lng]);
    return { x: p.x, y: p.y };
  }
}

function taskIcon(color, className) {
  return L.divIcon({
    className,
    html: `<div style="width:14px;height:14px;transform:rotate(45deg);background:${color};border:2px solid #fff;box-shadow:0 0 2px #000"></div>`,
    iconSize: [14, 14],
    iconAnchor: [7, 7],
  });
}
