// guardian studio: the views packages register (a map of the state, ...), the scenario tests
// and the diff against the saved previous version. Loaded after studio.js (its helpers).
"use strict";

let selectedItem = null;  // the marker clicked last: its detail is redrawn after each clean edit
let detailsAsked = 0;  // answers to older detail requests (an earlier click or edit) are dropped

function viewRequest(extra) {
  return Object.assign({ path: currentPath, text: $("source").value, state: stateField(),
                         view: $("view-name").value }, extra);
}

async function loadViews() {
  const data = await api("GET", "/api/views");
  fillSelect($("view-name"), data.views.map((v) => v.name));
  [...$("view-name").options].forEach((o, i) => { o.textContent = data.views[i].title; });
  if (!data.views.length) $("view-picture").replaceChildren(element("p", "no view is installed"));
}

async function drawView() {
  const picture = $("view-picture");
  if (!$("view-name").value) return;
  picture.replaceChildren(element("p", "drawing…"));
  $("view-detail").replaceChildren();
  selectedItem = null;
  detailsAsked++;  // a detail still on its way belongs to the old picture
  try {
    const data = await api("POST", "/api/view", viewRequest({}));
    if (!data.applies) { picture.replaceChildren(element("p", "this view does not apply to the state")); return; }
    picture.replaceChildren(gridScene(data.scene, showDetail), legend(data.scene),
                            element("p", data.scene.caption, "caption"));
  } catch (err) {
    picture.replaceChildren(element("p", `not drawn: ${err.message}`, "error-box"));
  }
}

function legend(scene) {
  const line = element("p", undefined, "legend");
  const entry = (colour, label, outline) => {
    const swatch = element("span", undefined, "swatch");
    swatch.style[outline ? "border" : "background"] = outline ? `3px solid ${colour}` : colour;
    line.append(swatch, element("span", ` ${label}  `));
  };
  entry(heatColour(0, 0, 1), "low value");
  entry(heatColour(1, 0, 1), "high value");
  for (const mark of Object.values(scene.marks || {})) entry(mark.color, mark.label, true);
  for (const kind of Object.values(scene.kinds || {})) entry(kind.color, kind.label);
  line.appendChild(element("span", "· click a clickable marker for its detail"));
  return line;
}

async function showDetail(item) {
  document.querySelectorAll("#view-picture g.marker.selected").forEach((g) => g.classList.remove("selected"));
  document.querySelectorAll(`#view-picture g.marker`).forEach((g) => { if (g.dataset.id === item) g.classList.add("selected"); });
  selectedItem = item;
  const asked = ++detailsAsked;
  const detail = $("view-detail");
  detail.dataset.item = item;
  detail.classList.add("busy");
  try {
    const data = await api("POST", "/api/view", viewRequest({ item }));
    if (asked !== detailsAsked) return;
    const list = element("ul");
    for (const row of data.rows) {
      const line = element("li", undefined, row.allowed ? "allowed" : "refused");
      line.dataset.action = row.action;
      line.appendChild(element("strong", `${row.label}: ${row.allowed ? "allowed" : "not allowed"}`));
      if (!row.allowed) line.appendChild(element("span", ` — ${row.why}`, "why"));
      list.appendChild(line);
    }
    detail.replaceChildren(element("h3", data.title), list);
  } catch (err) {
    detail.replaceChildren(element("p", `no detail: ${err.message}`, "error-box"));
  } finally {
    if (asked === detailsAsked) detail.classList.remove("busy");
  }
}

// ------------------------------------------------------------------ tests and diff
async function runTests() {
  const box = $("tests");
  box.replaceChildren(element("p", "running the scenario tests…"));
  try {
    const data = await api("POST", "/api/tests", { path: currentPath, text: $("source").value });
    if (!data.tests.length) { box.replaceChildren(element("p", `no .test file names ${currentPath}`)); return; }
    const list = element("ul");
    for (const o of data.outcomes) {
      const line = element("li", `${o.passed ? "PASS" : "FAIL"} ${o.file}:${o.line} ${o.scenario}`, o.passed ? "pass" : "fail");
      line.dataset.scenario = o.scenario;
      for (const why of o.failures.concat(o.error ? [o.error] : [])) line.appendChild(element("span", why, "why"));
      list.appendChild(line);
    }
    box.replaceChildren(element("p", `${data.passed} passed, ${data.failed} failed (${data.tests.join(", ")})`, "summary"), list);
  } catch (err) {
    box.replaceChildren(element("p", `tests not run: ${err.message}`, "error-box"));
  }
}

async function runDiff() {
  const box = $("diff");
  box.replaceChildren(element("p", "comparing with the saved previous version…"));
  try {
    const data = await api("POST", "/api/diff", { path: currentPath, text: $("source").value });
    const list = element("ul");
    for (const c of data.changed) {
      const line = element("li", `${c.file}:${c.line} ${c.scenario}`, "changed");
      line.dataset.scenario = c.scenario;
      for (const d of c.differences) line.appendChild(element("pre", d));
      list.appendChild(line);
    }
    box.replaceChildren(element("p", `${data.changed.length} of ${data.scenarios} scenarios answer differently ` +
                                     `than ${data.backup}`, "summary"), list);
  } catch (err) {
    box.replaceChildren(element("p", `no diff: ${err.message}`, "error-box"));
  }
}

$("view-button").addEventListener("click", drawView);
$("tests-button").addEventListener("click", runTests);
$("diff-button").addEventListener("click", runDiff);
afterCleanDiagnostics.push(() => { if (selectedItem) showDetail(selectedItem); });
loadViews().catch((err) => setStatus(`cannot list the views: ${err.message}`, true));
