// Thin client of the quadfield job API; every failure becomes an ApiError carrying the API's `detail` sentence.

export class ApiError extends Error {
  constructor(code, detail, status) {
    super(detail);
    this.code = code;
    this.status = status;
  }
}

async function errorFrom(response) {
  let body = null;
  try {
    body = await response.json();
  } catch {
    // not JSON: a proxy or a crashed server answered
  }
  if (body && typeof body.detail === "string") return new ApiError(body.error || "error", body.detail, response.status);
  return new ApiError("http_" + response.status, `The server answered ${response.status} ${response.statusText}.`, response.status);
}

async function request(url, options = {}) {
  let response;
  try {
    response = await fetch(url, options);
  } catch {
    throw new ApiError("network", "The service could not be reached; is it running?", 0);
  }
  if (!response.ok) throw await errorFrom(response);
  return response;
}

/** POST /v1/jobs with the mesh file; returns {id, status, links}. */
export async function submitJob(file, { method, targetFaces, symmetry } = {}) {
  const form = new FormData();
  form.append("file", file, file.name);
  const query = new URLSearchParams();
  if (method) query.set("method", method);
  if (targetFaces) query.set("target_faces", String(targetFaces));
  if (symmetry) query.set("symmetry", symmetry);
  const response = await request(`/v1/jobs?${query}`, { method: "POST", body: form });
  return response.json();
}

export async function getJob(id) {
  return (await request(`/v1/jobs/${encodeURIComponent(id)}`)).json();
}

export async function getText(url) {
  return (await request(url)).text();
}

export async function getJson(url) {
  return (await request(url)).json();
}

/** Poll a job until it is finished, reporting each state; resolves with the final job. */
export async function waitForJob(id, onUpdate, intervalMs = 400) {
  for (;;) {
    const job = await getJob(id);
    onUpdate(job);
    if (job.status === "succeeded" || job.status === "failed") return job;
    await new Promise((resolve) => setTimeout(resolve, intervalMs));
  }
}
