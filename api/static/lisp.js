// Pretty-printing the champion's LISP programs: one line when it fits, else indented.

/** Parse s-expression text into nested arrays of atoms; null if it does not read. */
export function readSexp(text) {
  const tokens = String(text).match(/\(|\)|[^\s()]+/g) || [];
  let at = 0;
  function read() {
    if (at >= tokens.length) throw new Error("unexpected end");
    const token = tokens[at++];
    if (token === ")") throw new Error("unexpected )");
    if (token !== "(") return token;
    const list = [];
    while (tokens[at] !== ")") {
      if (at >= tokens.length) throw new Error("missing )");
      list.push(read());
    }
    at += 1;
    return list;
  }
  try {
    const tree = read();
    return at === tokens.length ? tree : null;
  } catch {
    return null;
  }
}

function flat(node) {
  return Array.isArray(node) ? `(${node.map(flat).join(" ")})` : node;
}

function layout(node, indent, width) {
  const oneLine = flat(node);
  if (!Array.isArray(node) || indent + oneLine.length <= width) return oneLine;
  const [head, ...args] = node;
  const pad = " ".repeat(indent + 2);
  const lines = args.map((arg) => pad + layout(arg, indent + 2, width));
  return `(${flat(head)}\n${lines.join("\n")})`;
}

/** The program laid out within `width` columns, children indented by two spaces. */
export function prettyLisp(text, width = 56) {
  const tree = readSexp(text);
  return tree === null ? String(text) : layout(tree, 0, width);
}

/** Nodes in a program (what the tree-size chart counts, per segment). */
export function nodeCount(text) {
  const count = (node) => (Array.isArray(node) ? node.slice(1).reduce((n, c) => n + count(c), 1) : 1);
  const tree = readSexp(text);
  return tree === null ? null : count(tree);
}
