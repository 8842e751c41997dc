// Download the uploaded map's rule as a fleet-standard export: GET maps/{id}/export?format=...
// (a zip: VDA 5050 zone set, Nav2 route graph + speed mask, or Open-RMF nav graph; docs/EXPORTS.md).
// "at the step shown": a timed rule is exported as its field at the playback step (time=); a
// static one ignores it. "whole cycle": a timed map rule's phase plan (phases=N: one folder per
// window and schedule.json, the times to switch); a static rule has one field, exported once.
// Self-contained: it reads the uploaded map's id through window.editorState() and, where the map
// is not uploaded yet, presses the page's own Upload button first.

import {request} from "./api.js";

const $ = (id) => document.getElementById(id);

async function uploadedMapId() {
  if (window.editorState().mapId) return window.editorState().mapId;
  $("upload").click();
  for (let waited = 0; waited < 30000; waited += 100) {
    await new Promise((resolve) => setTimeout(resolve, 100));
    const s = window.editorState();
    if (s.mapId) return s.mapId;
    if (s.errors.length) return null;  // the upload was refused; the page shows why
  }
  return null;
}

// Every 4xx body is {"detail": message} or {"detail": [{loc, msg}, ...]} (server/errors.py).
function refusal(status, body) {
  const detail = body?.detail;
  const text = Array.isArray(detail) ? detail.map((d) => `${d.loc}: ${d.msg}`).join("; ") : String(detail ?? "");
  return `export refused (${status}): ${text}`;
}

// The query, and what the note under the button says about it.
async function query(id, format) {
  const params = new URLSearchParams({format});
  if ($("export-when").value !== "cycle") {
    params.set("time", String(window.editorState().frame));
    return {params, note: ""};
  }
  // The map's own rule is exported (not the menu's policy): its period says whether it has a cycle.
  const r = await request("GET", `maps/${encodeURIComponent(id)}`);
  const period = r.ok ? r.data.period : null;
  if (!period) return {params, note: "the map's rule is static: one field, exported once"};
  const phases = $("export-phases").value;
  params.set("phases", phases);
  return {params, note: `phase plan: ${phases} windows of ${period / Number(phases)} steps over the period of ` +
                        `${period}; schedule.json says when each folder holds`};
}

async function download() {
  const button = $("export");
  button.disabled = true;
  try {
    const id = await uploadedMapId();
    if (!id) return;
    const format = $("export-format").value;
    const {params, note} = await query(id, format);
    // Fetched, not followed as a link, so that a refusal shows here instead of being saved as the zip.
    const r = await fetch(`maps/${encodeURIComponent(id)}/export?${params}`);
    if (!r.ok) {
      $("export-note").textContent = refusal(r.status, await r.json().catch(() => null));
      return;
    }
    const named = /filename="([^"]+)"/.exec(r.headers.get("Content-Disposition") ?? "");
    const link = document.createElement("a");
    link.href = URL.createObjectURL(await r.blob());
    link.download = named ? named[1] : `${format}.zip`;  // the service's name for the file
    document.body.append(link);
    link.click();
    link.remove();
    setTimeout(() => URL.revokeObjectURL(link.href), 60000);
    $("export-note").textContent = note;
  } finally {
    button.disabled = false;
  }
}

$("export-when").addEventListener("change", () => { $("export-phases").hidden = $("export-when").value !== "cycle"; });
$("export").addEventListener("click", download);
