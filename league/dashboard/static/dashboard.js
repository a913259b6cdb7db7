// The dashboard's script: the API token, the forms that post to the JSON API, live job rows.
// Pages render everything server-side; this file only sends what changes state and refreshes
// the jobs table. Text from the server is set with textContent, never parsed as HTML.
"use strict";

const TOKEN_KEY = "arboids-api-token";
const POLL_MS = 1000;
const ACTIVE = ["queued", "running"];  // a job whose worker still writes its row

// --- the token: asked for once, kept in sessionStorage, sent as the bearer header -----------

function token() {
  return sessionStorage.getItem(TOKEN_KEY);
}

function showTokenState() {
  const kept = token() !== null;
  document.getElementById("token-form").hidden = kept;
  document.getElementById("token-kept").hidden = !kept;
}

function setUpToken() {
  const form = document.getElementById("token-form");
  form.addEventListener("submit", (event) => {
    event.preventDefault();
    const value = form.elements.token.value.trim();
    if (value) sessionStorage.setItem(TOKEN_KEY, value);
    form.reset();
    showTokenState();
  });
  document.getElementById("token-forget").addEventListener("click", () => {
    sessionStorage.removeItem(TOKEN_KEY);
    showTokenState();
  });
  showTokenState();
}

// --- forms that post JSON to the API -------------------------------------------------------

// The JSON body of a form: a field named "a.b" sets body.a.b; empty fields are left out;
// number inputs send numbers and fields marked data-json send their parsed text.
function formBody(form) {
  const body = {};
  for (const field of form.elements) {
    if (!field.name || field.value === "") continue;
    let value = field.value;
    if (field.type === "number") value = Number(value);
    else if ("json" in field.dataset) value = JSON.parse(value);
    const path = field.name.split(".");
    let target = body;
    for (const key of path.slice(0, -1)) target = target[key] ??= {};
    target[path[path.length - 1]] = value;
  }
  return body;
}

function say(form, text, outcome, link) {
  const line = form.querySelector(".form-status");
  line.className = `form-status ${outcome}`;
  line.textContent = text;
  if (link) {
    const anchor = document.createElement("a");
    anchor.href = link.href;
    anchor.textContent = link.text;
    line.append(" ", anchor);
  }
}

// A refusal in one line: the API's detail, or the 422's message naming each field.
function refusal(status, answer) {
  const detail = answer.message ?? (typeof answer.detail === "string" ? answer.detail : "");
  const hint = status === 401 || status === 403
    ? " Enter the API token at the top of the page." : "";
  return `Refused (${status}): ${detail}.${hint}`;
}

async function submit(form) {
  let body;
  try {
    body = formBody(form);
  } catch (error) {
    say(form, `Not sent: the config is not valid JSON (${error.message}).`, "refused");
    return;
  }
  const headers = { "Content-Type": "application/json" };
  if (token() !== null) headers.Authorization = `Bearer ${token()}`;
  say(form, "Sending…", "");
  let response;
  try {
    response = await fetch(form.dataset.endpoint, { method: "POST", headers, body: JSON.stringify(body) });
  } catch (error) {
    say(form, `Not sent: ${error.message}.`, "refused");
    return;
  }
  const answer = await response.json().catch(() => ({}));
  if (!response.ok) {
    say(form, refusal(response.status, answer), "refused");
    if (response.status === 401 || response.status === 403) showTokenState();
    return;
  }
  if (answer.kind !== undefined) {  // a job
    const page = (form.dataset.jobLink ?? "").replace("{league}", answer.league);
    say(form, `Job ${answer.id.slice(0, 8)} (${answer.kind}) ${answer.status}.`, "accepted",
        page && page !== location.pathname ? { href: page, text: "Follow it" } : null);
    document.dispatchEvent(new CustomEvent("job-launched"));
  } else {
    say(form, `Ensemble ${answer.name} created.`, "accepted",
        { href: location.pathname, text: "Reload to use it" });
  }
}

function setUpForms() {
  for (const form of document.querySelectorAll("form.api-form")) {
    form.addEventListener("submit", (event) => {
      event.preventDefault();
      submit(form);
    });
  }
}

// --- the jobs table: polls GET /jobs?league= while a job is queued or running ----------------

function when(iso) {
  return new Date(iso).toISOString().replace("T", " ").slice(0, 19) + " UTC";
}

function showJob(table, job) {
  let row = table.querySelector(`tr[data-job="${job.id}"]`);
  if (row === null) {
    row = document.getElementById("job-row").content.firstElementChild.cloneNode(true);
    row.dataset.job = job.id;
    table.tBodies[0].prepend(row);
  }
  const field = (name) => row.querySelector(`[data-field="${name}"]`);
  field("id").textContent = job.id.slice(0, 8);
  field("kind").textContent = job.kind;
  field("status").textContent = job.status;
  field("status").className = `status status-${job.status}`;
  field("progress").textContent = `${(job.progress * 100).toFixed(1)}%`;
  row.querySelector("progress").value = job.progress;
  field("message").textContent = job.message;
  field("updated_at").textContent = when(job.updated_at);
  row.querySelector("button.cancel").hidden = !ACTIVE.includes(job.status);
}

function setUpJobs() {
  const table = document.getElementById("jobs");
  if (table === null) return;
  const problem = document.getElementById("jobs-error");
  let timer = null;

  async function refresh() {
    clearTimeout(timer);
    let jobs;
    try {
      const response = await fetch(`/jobs?league=${encodeURIComponent(table.dataset.league)}`);
      if (!response.ok) throw new Error(`the API answered ${response.status}`);
      jobs = await response.json();
      problem.hidden = true;
    } catch (error) {
      problem.textContent = `Cannot refresh the jobs: ${error.message}.`;
      problem.hidden = false;
      timer = setTimeout(refresh, 5 * POLL_MS);
      return;
    }
    // The API lists the newest first; prepending oldest first keeps that order.
    for (const job of jobs.slice().reverse()) showJob(table, job);
    document.getElementById("jobs-empty").hidden = jobs.length > 0;
    if (jobs.some((job) => ACTIVE.includes(job.status))) {
      timer = setTimeout(refresh, POLL_MS);
    }
  }

  // Cancel is a DELETE with the token, like every change; a refusal is said under the table.
  const refused = document.getElementById("jobs-refused");
  table.addEventListener("click", async (event) => {
    const button = event.target.closest("button.cancel");
    if (button === null) return;
    const headers = token() === null ? {} : { Authorization: `Bearer ${token()}` };
    button.disabled = true;
    let response;
    try {
      response = await fetch(`/jobs/${button.closest("tr").dataset.job}`, { method: "DELETE", headers });
    } catch (error) {
      response = null;
      refused.textContent = `Not cancelled: ${error.message}.`;
    }
    button.disabled = false;
    if (response !== null && !response.ok) {
      refused.textContent = refusal(response.status, await response.json().catch(() => ({})));
      if (response.status === 401 || response.status === 403) showTokenState();
    }
    refused.hidden = response !== null && response.ok;
    refresh();
  });
  document.addEventListener("job-launched", refresh);
  refresh();
}

document.addEventListener("DOMContentLoaded", () => {
  setUpToken();
  setUpForms();
  setUpJobs();
});
