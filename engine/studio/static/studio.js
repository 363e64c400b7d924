// guardian studio: a textarea editor with line numbers and highlighting, diagnostics on edit, solve of a state.
"use strict";

const DEBOUNCE_MS = 100;  // a pause in typing this long asks for diagnostics
const $ = (id) => document.getElementById(id);
let currentPath = null;
let diagnosticsTimer = null;
let diagnosticsAsked = 0;  // answers to older requests are dropped
let shownMarks = {};  // the marks of the last diagnostics, kept while the next ones are asked for
const afterCleanDiagnostics = [];  // panels that redraw when an edit leaves the rule set free of errors

async function api(method, url, body) {
  const options = { method, headers: { "Content-Type": "application/json" } };
  if (body !== undefined) options.body = JSON.stringify(body);
  const response = await fetch(url, options);
  const data = await response.json().catch(() => ({ error: response.statusText }));
  if (!response.ok) throw Object.assign(new Error(data.error || response.statusText), { status: response.status, data });
  return data;
}

function setStatus(text, isError) {
  $("status").textContent = text;
  $("status").className = isError ? "error" : "";
}

function element(tag, text, className) {
  const node = document.createElement(tag);
  if (text !== undefined) node.textContent = text;
  if (className) node.className = className;
  return node;
}

// ------------------------------------------------------------------ editor and gutter
// The coloured copy under the text area (highlight.js): each edit redraws the lines it changed.
let highlightedLines = [];

function drawHighlight() {
  highlightedLines = redrawChangedLines($("highlight-text"), highlightedLines, $("source").value);
  followScroll();
}

function followScroll() {
  const source = $("source");
  $("gutter").scrollTop = source.scrollTop;
  $("highlight-text").style.transform = `translate(${-source.scrollLeft}px, ${-source.scrollTop}px)`;
}

function drawGutter(marks) {
  const lines = $("source").value.split("\n").length;
  const gutter = $("gutter");
  gutter.replaceChildren();
  for (let line = 1; line <= lines; line++) {
    const number = element("span", String(line));
    number.dataset.line = line;
    if (marks[line]) { number.className = marks[line].severity; number.title = marks[line].message; }
    gutter.appendChild(number);
  }
  gutter.scrollTop = $("source").scrollTop;
}

function goToLine(line, column) {
  const source = $("source");
  const lines = source.value.split("\n");
  let offset = 0;
  for (let i = 0; i < line - 1 && i < lines.length; i++) offset += lines[i].length + 1;
  offset += Math.max(0, (column || 1) - 1);
  source.focus();
  source.setSelectionRange(offset, offset);
  const lineHeight = source.scrollHeight / Math.max(1, lines.length);
  source.scrollTop = Math.max(0, (line - 5) * lineHeight);
}

function showDiagnostics(found) {
  const list = $("diagnostics");
  list.replaceChildren();
  const marks = {};
  const order = { error: 0, warning: 1, note: 2 };
  for (const d of found) {
    const mine = !d.file || d.file === currentPath;
    if (mine && d.line && (!marks[d.line] || order[d.severity] < order[marks[d.line].severity])) marks[d.line] = d;
    const where = `${d.file || currentPath}:${d.line ?? "?"}:${d.column ?? "?"}`;
    const item = element("li", `${where} ${d.severity}: ${d.message} [${d.code}]`, d.severity);
    item.dataset.line = d.line ?? "";
    if (d.hint) item.appendChild(element("span", `hint: ${d.hint}`, "hint"));
    if (mine && d.line) item.addEventListener("click", () => goToLine(d.line, d.column));
    list.appendChild(item);
  }
  $("diagnostic-count").textContent = `(${found.length})`;
  shownMarks = marks;
  drawGutter(marks);
}

// A text that does not parse is first answered with the parser's first error (one parse), so
// the line is marked at once; the list of every broken item follows.
async function askDiagnostics() {
  if (!currentPath) return;
  const asked = ++diagnosticsAsked;
  try {
    for (const quick of [true, false]) {
      const data = await api("POST", "/api/diagnostics", { path: currentPath, text: $("source").value, quick });
      if (asked !== diagnosticsAsked) return;
      showDiagnostics(data.diagnostics);
      if (data.complete) {
        if (!data.diagnostics.some((d) => d.severity === "error")) afterCleanDiagnostics.forEach((redraw) => redraw());
        return;
      }
    }
  } catch (err) {
    setStatus(`diagnostics: ${err.message}`, true);
  }
}

function onEdit() {
  drawHighlight();
  drawGutter(shownMarks);  // the line count may have changed; the marks stay until the engine answers
  clearTimeout(diagnosticsTimer);
  diagnosticsTimer = setTimeout(askDiagnostics, DEBOUNCE_MS);
}

// ------------------------------------------------------------------ files
async function openFile(path) {
  try {
    const data = await api("GET", `/api/file?path=${encodeURIComponent(path)}`);
    currentPath = data.path;
    $("source").value = data.text;
    $("source").scrollTop = 0;
    drawHighlight();
    $("norms-file").value = path;
    setStatus(`opened ${path}`);
    await askDiagnostics();
  } catch (err) {
    setStatus(`refused: ${err.message} (${err.status})`, true);
  }
}

async function saveFile() {
  try {
    const data = await api("POST", "/api/file", { path: currentPath, text: $("source").value });
    setStatus(`saved ${data.saved}` + (data.backup ? ` (previous version in ${data.backup})` : ""));
  } catch (err) {
    setStatus(`not saved: ${err.message}`, true);
  }
}

// guardian norms fmt's layout of the editor's text, put in place of it as an edit (undo takes it
// back); saved only by save. A text that does not parse is left alone, its error listed.
async function formatText() {
  try {
    const data = await api("POST", "/api/format", { path: currentPath, text: $("source").value });
    if (!data.changed) { setStatus("already in fmt's layout"); return; }
    replaceEditorText(data.text);
    setStatus("formatted (not saved)");
  } catch (err) {
    setStatus(`not formatted: ${err.message}`, true);
    if (err.data && err.data.diagnostics) showDiagnostics(err.data.diagnostics);
  }
}

function replaceEditorText(text) {
  const source = $("source");
  source.focus();
  source.select();
  // insertText keeps the browser's undo history and fires "input" (onEdit); where a browser
  // lacks it, the value is set and the edit announced by hand.
  if (!document.execCommand("insertText", false, text) || source.value !== text) {
    source.value = text;
    source.dispatchEvent(new Event("input"));
  }
}

function fillSelect(select, names) {
  select.replaceChildren(...names.map((name) => { const o = element("option", name); o.value = name; return o; }));
}

const WRITTEN_STATE = "//written";  // the state menu's entry for facts typed in the page (no listed file has "//")

// the request's state: a file of the folder, or {text} for the facts written in the page
function stateField() {
  return $("state-file").value === WRITTEN_STATE ? { text: $("state-text").value } : $("state-file").value;
}

function showStateWriter() {
  $("state-text").hidden = $("state-file").value !== WRITTEN_STATE;
}

async function loadFiles() {
  const data = await api("GET", "/api/files");
  fillSelect($("norms-file"), data.files.filter((f) => f.endsWith(".norms")));
  fillSelect($("state-file"), data.files.filter((f) => f.endsWith(".lp") || f.endsWith(".json")));
  const written = element("option", "a state written here…");
  written.value = WRITTEN_STATE;
  $("state-file").appendChild(written);
  showStateWriter();
  const wanted = decodeURIComponent(location.hash.slice(1)) || data.start || $("norms-file").value;
  if (wanted) await openFile(wanted);
}

// ------------------------------------------------------------------ solve
function atomList(atoms, provenance) {
  const list = element("ul");
  for (const atom of atoms) {
    const item = element("li");
    item.appendChild(element("code", atom));
    for (const source of (provenance && provenance[atom]) || []) {
      const cited = `${source.rule}${source.title ? " " + JSON.stringify(source.title) : ""}` +
        (source.file ? ` at ${source.file}:${source.line}` : "") +
        (source.bindings && Object.keys(source.bindings).length ? ` with ${JSON.stringify(source.bindings)}` : "");
      const link = element("span", ` ← ${cited}`, "source-of");
      if (source.line && (!source.file || source.file === currentPath)) {
        link.style.cursor = "pointer";
        link.addEventListener("click", () => goToLine(source.line, 1));
      }
      item.appendChild(link);
    }
    list.appendChild(item);
  }
  return list;
}

function showAnswer(answer) {
  const results = $("results");
  results.replaceChildren();
  for (const [agent, result] of Object.entries(answer.agents)) {
    const box = element("div", undefined, "agent");
    box.dataset.agent = agent;
    box.appendChild(element("h3", `${agent}: ${result.feasible ? "feasible" : "infeasible"}`,
                            result.feasible ? "feasible" : "infeasible"));
    if (!result.feasible && result.reason) box.appendChild(element("p", result.reason, "infeasible"));
    if (result.lss) {
      box.appendChild(element("div", `least status set (${result.lss.length} atoms)`));
      box.appendChild(atomList(result.lss, result.provenance));
    }
    box.appendChild(element("div", `CASs (${result.cas.length}${result.complete ? "" : ", more exist"})`));
    const cases = element("ul", undefined, "cas-list");
    for (const cas of result.cas) {
      const item = element("li", undefined, "cas");
      item.appendChild(element("code", `{${cas.join(", ")}}`));
      cases.appendChild(item);
    }
    box.appendChild(cases);
    if (answer.verdicts && answer.verdicts[agent]) box.appendChild(verdictList(agent, answer.verdicts[agent]));
    if (answer.pareto && answer.pareto[agent]) box.appendChild(paretoBox(answer.pareto[agent]));
    results.appendChild(box);
  }
}

// one word per action; its explanation (engine.explain) is asked for when the row is opened
function verdictList(agent, verdicts) {
  const box = element("details", undefined, "verdicts");
  box.open = true;
  box.appendChild(element("summary", `actions (${verdicts.length}): verdicts, click one for its explanation`));
  const list = element("ul");
  for (const { action, verdict } of verdicts) {
    const item = element("li", undefined, "verdict");
    item.dataset.action = action;
    item.dataset.verdict = verdict;
    item.appendChild(element("code", action));
    item.appendChild(element("span", verdict, `word ${verdict.replaceAll(" ", "-")}`));
    item.addEventListener("click", () => explainAction(item, action));
    list.appendChild(item);
  }
  box.appendChild(list);
  return box;
}

async function explainAction(item, action) {
  let why = item.querySelector(".why");
  if (why) { why.remove(); return; }
  why = element("ul", undefined, "why");
  why.appendChild(element("li", "asking the engine…"));
  item.appendChild(why);
  try {
    const data = await api("POST", "/api/explain", { path: currentPath, text: $("source").value,
                                                      state: stateField(), action });
    why.replaceChildren(...data.explanation.reasons.map((reason) => {
      const line = element("li", reason.text);
      if (reason.line && (!reason.file || reason.file === currentPath)) {
        line.classList.add("goes-to");
        line.addEventListener("click", (event) => { event.stopPropagation(); goToLine(reason.line, 1); });
      }
      return line;
    }));
    why.dataset.verdict = data.verdict;
  } catch (err) {
    why.replaceChildren(element("li", `no explanation: ${err.message}`, "error"));
  }
}

// the Pareto front as a scatter of two objectives (chosen by the user), the POSS highlighted
function paretoBox(pareto) {
  const box = element("div", undefined, "pareto");
  if (!pareto.feasible) { box.appendChild(element("p", `no Pareto front: ${pareto.reason}`, "infeasible")); return box; }
  const names = pareto.objectives;
  box.appendChild(element("div", `Pareto front (${pareto.front.length} point${pareto.front.length === 1 ? "" : "s"}` +
                                 `${pareto.complete ? "" : ", time limit reached"}); the chosen POSS is the large dot: ` +
                                 (pareto.poss ? JSON.stringify(pareto.poss.objectives) : "none")));
  const axes = element("div", undefined, "axes");
  const pick = (label, chosen) => {
    const select = element("select");
    select.setAttribute("aria-label", label);
    for (const name of names) { const o = element("option", name); o.value = name; select.appendChild(o); }
    select.value = chosen;
    axes.appendChild(element("span", ` ${label} `));
    axes.appendChild(select);
    return select;
  };
  const xAxis = pick("x", names[0]);
  const yAxis = names.length > 1 ? pick("y", names[1]) : null;
  const plot = element("div", undefined, "plot");
  const draw = () => plot.replaceChildren(paretoScatter(pareto.front, pareto.poss, xAxis.value, yAxis ? yAxis.value : null));
  xAxis.addEventListener("change", draw);
  if (yAxis) yAxis.addEventListener("change", draw);
  draw();
  box.append(axes, plot);
  return box;
}

async function solve() {
  const results = $("results");
  results.replaceChildren(element("p", "solving…"));
  try {
    const answer = await api("POST", "/api/solve", { path: currentPath, text: $("source").value,
                                                     state: stateField(), choose: $("choose").value || null });
    showAnswer(answer);
    const state = stateField();
    setStatus(`solved ${typeof state === "string" ? state : "the state written here"}`);
  } catch (err) {
    results.replaceChildren(element("p", `not solved: ${err.message}`, "error-box"));
  }
}

// ------------------------------------------------------------------ wiring
$("source").addEventListener("input", onEdit);
$("source").addEventListener("scroll", followScroll);
$("norms-file").addEventListener("change", (e) => openFile(e.target.value));
$("state-file").addEventListener("change", showStateWriter);
$("open-button").addEventListener("click", () => openFile($("open-path").value));
$("save-button").addEventListener("click", saveFile);
$("format-button").addEventListener("click", formatText);
$("solve-button").addEventListener("click", solve);
loadFiles().catch((err) => setStatus(`cannot list the folder: ${err.message}`, true));
