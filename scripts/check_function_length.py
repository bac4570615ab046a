#!/usr/bin/env python3
"""Lists C++ functions longer than --max-function lines and files longer than --max-file lines.

Usage: scripts/check_function_length.py [--max-function 100] [--max-file 600] [--all] [paths...]
(default paths: the repository's src and apps). A function is a brace block opened at namespace or class scope whose header (the text
since the previous ';', '{' or '}') holds a '('; its length counts the lines from the header's first line to the
closing brace. Comments, string and character literals are blanked first. Exit code 1 when something is over.
"""
import argparse
import os
import re
import sys


def strip_code(text):
    """Returns text with comments, string and char literals replaced by spaces (newlines kept)."""
    out = []
    i, n = 0, len(text)
    while i < n:
        c = text[i]
        if text.startswith("//", i):
            j = text.find("\n", i)
            j = n if j < 0 else j
            out.append(" " * (j - i))
            i = j
        elif text.startswith("/*", i):
            j = text.find("*/", i + 2)
            j = n if j < 0 else j + 2
            out.append(re.sub(r"[^\n]", " ", text[i:j]))
            i = j
        elif c == 'R' and text.startswith('R"', i):
            m = re.match(r'R"([^(\s]*)\(', text[i:])
            if m:
                end = text.find(")" + m.group(1) + '"', i)
                end = n if end < 0 else end + len(m.group(1)) + 2
                out.append(re.sub(r"[^\n]", " ", text[i:end]))
                i = end
            else:
                out.append(c)
                i += 1
        elif c in "\"'":
            if c == "'" and i > 0 and (text[i - 1].isalnum()):  # digit separator 1'000
                out.append(" ")
                i += 1
                continue
            j = i + 1
            while j < n and text[j] != c and text[j] != "\n":
                j += 2 if text[j] == "\\" else 1
            j = min(j + 1, n)
            out.append(" " * (j - i))
            i = j
        else:
            out.append(c)
            i += 1
    return "".join(out)


def functions(path):
    """Yields (name, first_line, line_count) for each function body in the file."""
    with open(path, encoding="utf-8", errors="replace") as f:
        code = strip_code(f.read())
    code = re.sub(r"^[ \t]*#.*$", "", code, flags=re.M)  # preprocessor lines
    stack = []  # entries: (kind, header_name, start_line)
    header_start = 0  # offset where the current header begins
    line = 1
    line_at = []
    for idx, c in enumerate(code):
        line_at.append(line)
        if c == "\n":
            line += 1
    for idx, c in enumerate(code):
        if c == "{":
            header = code[header_start:idx]
            outer = all(kind in ("namespace", "class") for kind, _, _ in stack)
            stripped = header.strip()
            if not outer:
                kind = "block"
            elif re.match(r"^(inline\s+)?namespace\b", stripped) or stripped.startswith("extern"):
                kind = "namespace"
            elif re.search(r"\b(class|struct|union|enum)\b", stripped.split("(")[0]):
                kind = "class"
            elif "(" in stripped:
                kind = "function"
            else:
                kind = "block"
            first = header_start + (len(header) - len(header.lstrip()))
            name = ""
            m = re.search(r"([~\w:<>]+)\s*\(", stripped)
            if m:
                name = m.group(1)
            stack.append((kind, name, line_at[first] if first < len(line_at) else line_at[idx]))
            header_start = idx + 1
        elif c == "}":
            if stack:
                kind, name, start = stack.pop()
                if kind == "function":
                    yield name, start, line_at[idx] - start + 1
            header_start = idx + 1
        elif c == ";":
            header_start = idx + 1
        elif c == ":" and stack and stack[-1][0] == "class":
            # access specifiers (public:) end a header inside a class
            prev = code[header_start:idx].strip()
            if prev in ("public", "private", "protected"):
                header_start = idx + 1


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    parser.add_argument("paths", nargs="*", default=[os.path.join(root, "src"), os.path.join(root, "apps")])
    parser.add_argument("--max-function", type=int, default=100)
    parser.add_argument("--max-file", type=int, default=600)
    parser.add_argument("--all", action="store_true", help="list every function over 60 lines too")
    args = parser.parse_args()
    files = []
    for p in args.paths:
        if os.path.isfile(p):
            files.append(p)
        for root, _, names in os.walk(p):
            files += [os.path.join(root, x) for x in names if x.endswith((".cc", ".h", ".cpp", ".hpp"))]
    over = 0
    show = 60 if args.all else args.max_function
    for path in sorted(files):
        with open(path, encoding="utf-8", errors="replace") as f:
            n = sum(1 for _ in f)
        if n > args.max_file:
            print(f"{os.path.relpath(path)}: file {n} lines (> {args.max_file})")
            over += 1
        for name, start, count in functions(path):
            if count > show:
                flag = f" (> {args.max_function})" if count > args.max_function else ""
                print(f"{os.path.relpath(path)}:{start}: {name or '<function>'} {count} lines{flag}")
                over += count > args.max_function
    print(f"{over} over the limits" if over else "no function or file over the limits")
    return 1 if over else 0


if __name__ == "__main__":
    sys.exit(main())
