// The page: upload form -> job -> progress -> quad mesh, report, downloads and view toggles.
import "./style.css";
import { ApiError, getJson, getText, submitJob, waitForJob } from "./api.js";
import { parseObj } from "./obj.js";
import { MeshView } from "./view.js";

const $ = (id) => document.getElementById(id);
const ACCEPTED = ["obj", "ply", "stl", "off", "glb"];
const STAGE_NAMES = {
  queued: "Waiting for a worker",
  load: "Loading the mesh",
  field: "Computing the frame field",
  quadrangulate: "Quadrangulating",
  quality: "Measuring quality",
  done: "Done",
};

const view = new MeshView($("canvas"));
let file = null;
let job = null; // the finished job shown now
let fieldRequest = null;

function setState(state) {
  document.body.dataset.state = state; // idle | running | busy | done | error: lets tests and styles follow the page
  updateShown();
}

function updateShown() {
  document.body.dataset.shown = view.quad ? "quads" : view.input ? "input" : "none";
}

function showError(message) {
  $("error").textContent = message;
  $("error").hidden = !message;
}

function setProgress(fraction, text) {
  $("progress").hidden = false;
  $("progress-fill").style.width = `${Math.round(100 * Math.max(0, Math.min(1, fraction)))}%`;
  $("progress-text").textContent = text;
}

function chooseFile(candidate) {
  if (!candidate) return;
  const ext = candidate.name.split(".").pop().toLowerCase();
  if (!ACCEPTED.includes(ext)) {
    showError(`"${candidate.name}" is not a supported mesh file; use ${ACCEPTED.map((e) => e.toUpperCase()).join(", ")}.`);
    return;
  }
  file = candidate;
  showError("");
  $("drop-text").innerHTML = "";
  $("drop-text").append(
    Object.assign(document.createElement("strong"), { textContent: file.name }),
    Object.assign(document.createElement("small"), { textContent: ` (${(file.size / 1024).toFixed(0)} KiB) · click to change` }),
  );
  $("submit").disabled = false;
}

// ------------------------------------------------------------------ upload
$("file-input").addEventListener("change", (e) => chooseFile(e.target.files[0]));
const drop = $("drop-zone");
for (const type of ["dragenter", "dragover"]) {
  drop.addEventListener(type, (e) => {
    e.preventDefault();
    drop.classList.add("over");
  });
}
for (const type of ["dragleave", "drop"]) drop.addEventListener(type, () => drop.classList.remove("over"));
drop.addEventListener("drop", (e) => {
  e.preventDefault();
  chooseFile(e.dataTransfer.files[0]);
});
// a file dropped anywhere else must not make the browser navigate away from the page
window.addEventListener("dragover", (e) => e.preventDefault());
window.addEventListener("drop", (e) => e.preventDefault());

$("upload-form").addEventListener("submit", async (e) => {
  e.preventDefault();
  if (!file) return;
  await runJob(file, {
    method: $("method").value,
    targetFaces: parseInt($("target-faces").value, 10) || null,
    symmetry: $("symmetry").value,
  });
});

async function runJob(meshFile, options) {
  showError("");
  $("submit").disabled = true;
  $("report").hidden = true;
  $("view-options").hidden = true;
  view.clear();
  job = null;
  fieldRequest = null;
  setState("running");
  setProgress(0, "Uploading…");
  try {
    const created = await submitJob(meshFile, options);
    history.replaceState(null, "", `#job=${created.id}`);
    await showJob(created.id);
  } catch (err) {
    fail(err);
  } finally {
    $("submit").disabled = !file;
  }
}

function fail(err) {
  console.warn(err);
  showError(err instanceof ApiError ? err.message : `Something went wrong in the page: ${err.message}`);
  $("progress").hidden = true;
  setState("error");
}

async function showJob(id) {
  setState("running");
  // the validated input is shown while the job runs, once a worker has read it (past the load stage)
  let inputShown = null;
  const finished = await waitForJob(id, (j) => {
    const stage = STAGE_NAMES[j.stage] || j.stage || j.status;
    setProgress(j.progress || 0, `${stage} · ${Math.round(100 * (j.progress || 0))}%`);
    if (!inputShown && j.status === "running" && !["queued", "load"].includes(j.stage)) inputShown = loadInput(id);
  });
  if (finished.status === "failed") {
    throw new ApiError(finished.error?.code || "job_failed", `The job failed: ${finished.error?.detail || "no reason given"}`);
  }
  const text = await getText(finished.links.quadmesh_obj);
  const { positions, faces } = parseObj(text, 4);
  await (inputShown || loadInput(id));
  view.setQuadMesh(positions, faces);
  showMarkerCounts(view.counts.irregular);
  job = finished;
  showReport(finished);
  $("view-options").hidden = false;
  $("progress").hidden = true;
  await applyToggles();
  setState("done");
}

/** The legend's counts of the markers drawn, by valence class. */
function showMarkerCounts(irregular) {
  let other = 0;
  for (const [valence, ids] of irregular) if (valence !== 3 && valence !== 5) other += ids.length;
  $("count-v3").textContent = (irregular.get(3) || []).length;
  $("count-v5").textContent = (irregular.get(5) || []).length;
  $("count-vother").textContent = other;
}

async function loadInput(id) {
  try {
    const text = await getText(`/v1/jobs/${id}/input`);
    const { positions, faces } = parseObj(text, 3);
    view.setInputMesh(positions, faces);
    updateShown();
  } catch (err) {
    console.warn("input mesh unavailable:", err.message);
  }
}

// ------------------------------------------------------------------ report
function fmt(value, digits = 3) {
  if (value === null || value === undefined) return "–";
  if (typeof value === "number") return Number.isInteger(value) ? value.toLocaleString("en-US") : value.toFixed(digits);
  return String(value);
}

function row(label, value, id) {
  const tr = document.createElement("tr");
  const th = Object.assign(document.createElement("th"), { textContent: label });
  const td = Object.assign(document.createElement("td"), { textContent: value });
  if (id) td.id = id;
  tr.append(th, td);
  return tr;
}

/** "load 1.2 s, quadrangulate 20 s (extract 18 s, ...), total 22 s": stages, their sub-steps ("stage.step"), the sum. */
/** The mirror plane enforced (its normal) and the share of mirrored vertices, or why there is none. */
function symmetryText(outcome, quality) {
  if (!outcome) return "–";
  if (!outcome.plane) return outcome.requested === "none" ? "none" : "none found";
  const n = outcome.plane.normal.map((x) => fmt(x, 2)).join(", ");
  const mirrored = quality?.mirrored_vertex_fraction;
  return `plane normal (${n})${mirrored == null ? "" : `, ${(100 * mirrored).toFixed(1)} % of vertices mirrored`}`;
}

function timingText(timings) {
  const stages = Object.entries(timings).filter(([k]) => !k.includes("."));
  const total = stages.reduce((sum, [, s]) => sum + s, 0);
  const parts = stages.map(([stage, seconds]) => {
    const steps = Object.entries(timings)
      .filter(([k]) => k.startsWith(stage + "."))
      .map(([k, s]) => `${k.slice(stage.length + 1)} ${s.toFixed(2)} s`);
    return `${stage} ${seconds.toFixed(2)} s${steps.length ? ` (${steps.join(", ")})` : ""}`;
  });
  return parts.length ? `${parts.join(", ")}; total ${total.toFixed(2)} s` : "–";
}

function showReport(j) {
  const q = j.quality || {};
  const body = $("report-body");
  body.innerHTML = "";
  const irregular = q.irregular_vertices || { total: null, by_valence: {} };
  const byValence = Object.entries(irregular.by_valence || {})
    .map(([k, n]) => `${n}×${k}`)
    .join(", ");
  const h = q.hausdorff;
  const angle = q.corner_angle_deviation_deg;
  const aspect = q.aspect_ratio;
  const input = j.report?.input;
  body.append(
    row("Quads", fmt(q.faces), "report-faces"),
    row("Vertices", fmt(q.vertices), "report-vertices"),
    row("Irregular vertices", `${fmt(irregular.total)}${byValence ? ` (valence ${byValence})` : ""}`, "report-irregular"),
    row("Hausdorff (of bbox diagonal)", h ? `${(100 * h.two_sided).toFixed(3)} %` : "–", "report-hausdorff"),
    row("Corner angle |θ−90°|", angle ? `mean ${fmt(angle.mean, 1)}°, p90 ${fmt(angle.p90, 1)}°` : "–"),
    row("Aspect ratio", aspect ? `mean ${fmt(aspect.mean, 2)}, p90 ${fmt(aspect.p90, 2)}` : "–"),
    row("Field", `${j.report?.field_source || j.params?.method || "–"}`),
    row("Symmetry", symmetryText(j.report?.symmetry, q.symmetry), "report-symmetry"),
  );
  if (input) body.append(row("Input triangles", fmt(input.faces)));
  body.append(row("Timings", timingText(j.timings || {}), "report-timings"));
  $("download-obj").href = j.links.quadmesh_obj;
  $("download-obj").download = `${j.id}.obj`;
  $("download-glb").href = j.links.quadmesh_glb;
  $("download-glb").download = `${j.id}.glb`;
  $("download-field").href = j.links.field;
  $("download-field").download = `${j.id}.field.json`;
  $("report").hidden = false;
}

// ------------------------------------------------------------------ toggles
async function ensureField() {
  if (!job || view.field) return;
  fieldRequest ||= getJson(job.links.field).then((field) => view.setField(field.u, field.v));
  await fieldRequest;
}

async function applyToggles() {
  const options = {
    wireframe: $("show-wireframe").checked,
    singularities: $("show-singularities").checked,
    field: $("show-field").checked,
    inputBeside: $("show-input").checked,
  };
  try {
    if (options.field) await ensureField();
  } catch (err) {
    fieldRequest = null;
    $("show-field").checked = options.field = false;
    showError(err instanceof ApiError ? err.message : `The frame field cannot be drawn: ${err.message}`);
  }
  view.setOptions(options);
  document.body.dataset.field = view.field && options.field ? "shown" : "hidden";
}

for (const id of ["show-wireframe", "show-singularities", "show-field", "show-input"]) {
  $(id).addEventListener("change", async () => {
    setState("busy");
    await applyToggles();
    setState("done");
  });
}

// ------------------------------------------------------------------ start
async function init() {
  setState("idle");
  try {
    const model = await getJson("/v1/model");
    if (!model.loaded) {
      for (const name of ["auto", "learned"]) {
        const option = $("method").querySelector(`option[value="${name}"]`);
        option.disabled = true;
        option.textContent += " – no checkpoint loaded";
      }
      $("method").value = "curvature";
    }
  } catch {
    // readiness is a hint only; a failed submit will say what is wrong
  }
  const match = location.hash.match(/job=([\w-]+)/);
  if (match) {
    try {
      await showJob(match[1]);
    } catch (err) {
      fail(err);
    }
  }
}

init();
