// The norm language's tokens as coloured spans, for the <pre> under the editor's text area.
// The token rules follow engine/language/norms.lark; anything else is left uncoloured. No token
// of the grammar spans a line (a string stops at a newline, a comment ends there), so a line is
// coloured alone and an edit redraws only the lines it changed.
"use strict";

const NORM_KEYWORDS = new Set([
  "include", "param", "fact", "define", "closed", "action", "for", "requires", "adds", "deletes", "when",
  "norm", "with", "overrides", "forbid", "permit", "oblige", "do", "not", "never", "invariant", "constraint",
  "objective", "maximize", "minimize", "sum", "count", "forbidden", "permitted", "obligatory", "done",
]);
// One alternative per token kind, tried at each position in this order (the grammar's terminals).
const NORM_TOKEN = /(#[^\n]*)|("(?:\\.|[^"\\\n])*")|([0-9]+(?:\.[0-9]+)?)|([A-Z][A-Za-z0-9_']*)|([a-z][A-Za-z0-9_']*)|(!=|<=|>=|[=<>+\-*\/\\])/g;
const TOKEN_CLASSES = ["tok-comment", "tok-string", "tok-number", "tok-variable", null, "tok-operator"];

function escapeHtml(text) {
  return text.replaceAll("&", "&amp;").replaceAll("<", "&lt;").replaceAll(">", "&gt;");
}

const OPENING_PARENTHESIS = /[ \t]*\(/y;  // sticky: tried at one position, so a keyword costs no copy of the text

// A name is a keyword unless a "(" follows it: then it is a predicate or function of that name.
function isKeyword(text, name, end) {
  if (!NORM_KEYWORDS.has(name)) return false;
  OPENING_PARENTHESIS.lastIndex = end;
  return !OPENING_PARENTHESIS.test(text);
}

function highlightNorms(text) {
  const out = [];
  let done = 0;
  NORM_TOKEN.lastIndex = 0;
  for (let match; (match = NORM_TOKEN.exec(text)) !== null;) {
    const kind = match.slice(1).findIndex((group) => group !== undefined);
    let className = TOKEN_CLASSES[kind];
    if (kind === 4 && isKeyword(text, match[0], NORM_TOKEN.lastIndex)) className = "tok-keyword";
    if (!className) continue;
    out.push(escapeHtml(text.slice(done, match.index)),
             `<span class="${className}">`, escapeHtml(match[0]), "</span>");
    done = NORM_TOKEN.lastIndex;
  }
  out.push(escapeHtml(text.slice(done)));
  return out.join("");
}

// The <code> under the editor holds one <span> per line (its text and its newline); `shown` is
// the lines it holds now. Only the lines between the unchanged first and last ones are redrawn:
// a keystroke in 100 KB costs one line's markup, not the whole text's.
function redrawChangedLines(code, shown, text) {
  const lines = text.split("\n");
  let first = 0;
  while (first < shown.length && first < lines.length && shown[first] === lines[first]) first++;
  let endShown = shown.length, endNew = lines.length;
  while (endShown > first && endNew > first && shown[endShown - 1] === lines[endNew - 1]) { endShown--; endNew--; }
  const fresh = document.createElement("template");
  // each line keeps its newline, so the last (even empty) line has its height in the <pre>
  fresh.innerHTML = lines.slice(first, endNew).map((line) => `<span>${highlightNorms(line)}\n</span>`).join("");
  for (let index = endShown - 1; index >= first; index--) code.children[index].remove();
  code.insertBefore(fresh.content, code.children[first] || null);
  return lines;
}
