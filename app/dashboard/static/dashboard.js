// bridgesafe dashboard: the little the server-rendered pages cannot do themselves.
// Loads slow sections (data-fragment-url) after the page and polls retrain jobs
// (data-poll-url); everything comes from this origin, nothing is logged to the console.
"use strict";

function loadFragments() {
  const sections = document.querySelectorAll("[data-fragment-url]");
  return Promise.all(Array.from(sections, async (section) => {
    const target = section.querySelector(".fragment") || section;
    try {
      const answer = await fetch(section.dataset.fragmentUrl, {credentials: "same-origin"});
      target.innerHTML = await answer.text();
      section.dataset.state = answer.ok ? "ready" : "error";
    } catch (error) {
      target.textContent = "Could not load this section: " + error;
      section.dataset.state = "error";
    }
  }));
}

const ACTIVE = new Set(["queued", "running"]);

async function pollJobs(section) {
  let jobs;
  try {
    const answer = await fetch(section.dataset.pollUrl, {credentials: "same-origin"});
    if (!answer.ok) { section.dataset.polling = "error"; return; }
    jobs = await answer.json();
  } catch (error) {
    section.dataset.polling = "error";
    return;
  }
  for (const job of jobs) {
    const row = section.querySelector(`tr[data-job="${job.id}"]`);
    if (!row) { window.location.reload(); return; }  // a new job: redraw the table
    const status = row.querySelector(".job-status");
    status.textContent = job.status;
    status.dataset.status = job.status;
    row.querySelector("progress").value = job.progress;
    row.querySelector(".job-progress").textContent = Math.round(job.progress * 100) + " %";
    row.querySelector(".job-message").textContent = job.message;
  }
  if (jobs.some((job) => ACTIVE.has(job.status))) {
    window.setTimeout(() => pollJobs(section), 1000);
  } else {
    section.dataset.polling = "done";
  }
}

document.addEventListener("DOMContentLoaded", () => {
  const jobs = document.querySelector("[data-poll-url]");
  if (jobs && jobs.dataset.polling === "yes") { window.setTimeout(() => pollJobs(jobs), 1000); }
  loadFragments().then(() => { document.body.dataset.ready = "all"; });
  document.body.dataset.ready = document.body.dataset.ready || "page";
});
