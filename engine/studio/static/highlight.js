// The norm language's tokens as coloured spans, for the <pre> under the editor's text area.
// The token rules follow engine/language/norms.lark; anything else is left uncoloured.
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
  return out.join("") + "\n";  // a last empty line still has its height in the <pre>
}
