// Download the uploaded map's rule as a fleet-standard export: GET maps/{id}/export?format=...
// (a zip: VDA 5050 zone set, Nav2 route graph + speed mask, or Open-RMF nav graph; docs/EXPORTS.md).
// A timed rule is exported as its field at the playback step shown (time=); a static one ignores it.
// Self-contained: it reads the uploaded map's id through window.editorState() and, where the map
// is not uploaded yet, presses the page's own Upload button first.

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

async function download() {
  const button = $("export");
  button.disabled = true;
  try {
    const id = await uploadedMapId();
    if (!id) return;
    const format = $("export-format").value;
    const link = document.createElement("a");
    const time = window.editorState().frame;
    link.href = `maps/${encodeURIComponent(id)}/export?format=${encodeURIComponent(format)}&time=${time}`;
    link.download = "";  // the service names the file (Content-Disposition)
    document.body.append(link);
    link.click();
    link.remove();
  } finally {
    button.disabled = false;
  }
}

$("export").addEventListener("click", download);
