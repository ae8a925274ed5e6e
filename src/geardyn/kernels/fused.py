"""Fused multiply-adds in the generated code: written out, so every path rounds alike.

The equations and the steps are sums of products (a stage input `u + h * (a k0 + b k1)`,
a force `k f(x) + c v`, an acceleration `p - R + cf P + ...`). A fused multiply-add
`fma(a, b, c) = a b + c` is one instruction and one rounding instead of two.

Letting LLVM contract products and sums itself (numba's fastmath "contract") was 20 %
faster on the lane step but gave different bits in the scalar step and in its lane form,
which contract different pairs; members would then depend on the path they take. So
the generated statements are rewritten here instead, each sum with a product operand
becoming a call of `fma`, and both forms carry the same calls. `fma` is LLVM's
`llvm.fma.f64`, correctly rounded by definition: one instruction where the machine has
it (x86 since 2013, every ARM64), a call of the C library's `fma` where not, the same bits
everywhere. The loop vectoriser widens it like any arithmetic.
"""

from __future__ import annotations

import ast

from numba import types
from numba.extending import intrinsic


@intrinsic
def fma(typingctx, a, b, c):
    """a * b + c rounded once (llvm.fma.f64)."""
    if not all(isinstance(x, types.Float) for x in (a, b, c)):
        return None
    signature = types.float64(types.float64, types.float64, types.float64)

    def codegen(context, builder, sig, args):
        values = [context.cast(builder, value, fromty, types.float64) for value, fromty in zip(args, sig.args)]
        return builder.fma(*values)

    return signature, codegen


class _FuseProducts(ast.NodeTransformer):
    """a * b + c -> fma(a, b, c); c + a * b -> fma(a, b, c); a * b - c -> fma(a, b, -c);
    c - a * b -> fma(-a, b, c), innermost first; the left product when both operands are
    products. Indices are left alone (integer arithmetic)."""

    def visit_Subscript(self, node: ast.Subscript) -> ast.Subscript:
        node.value = self.visit(node.value)
        return node

    def visit_BinOp(self, node: ast.BinOp) -> ast.AST:
        self.generic_visit(node)
        if not isinstance(node.op, (ast.Add, ast.Sub)):
            return node
        add, left, right = isinstance(node.op, ast.Add), node.left, node.right
        if _is_product(left):
            return _fma_call(left.left, left.right, right if add else _negated(right))
        if _is_product(right):
            return _fma_call(right.left if add else _negated(right.left), right.right, left)
        return node


def _is_product(node: ast.AST) -> bool:
    return isinstance(node, ast.BinOp) and isinstance(node.op, ast.Mult)


def _negated(node: ast.AST) -> ast.AST:
    return ast.UnaryOp(op=ast.USub(), operand=node)


def _fma_call(a: ast.AST, b: ast.AST, c: ast.AST) -> ast.Call:
    return ast.Call(func=ast.Name(id="fma", ctx=ast.Load()), args=[a, b, c], keywords=[])


def fused_line(line: str) -> str:
    """One line of generated code with its assignment's products and sums fused; any other
    line (a def, a loop, a docstring, a comment) as it was."""
    stripped = line.strip()
    if "=" not in stripped or stripped.startswith(("#", "def ", "for ", "if ", "return ", '"')) or "*" not in stripped:
        return line
    try:
        tree = ast.parse(stripped)
    except SyntaxError:
        return line
    if len(tree.body) != 1 or not isinstance(tree.body[0], ast.Assign):
        return line
    statement = tree.body[0]
    statement.value = _FuseProducts().visit(statement.value)
    return line[:len(line) - len(line.lstrip())] + ast.unparse(statement)


def fused(source: str) -> str:
    """Generated source with every assignment's products and sums fused (`fused_line`)."""
    return "\n".join(fused_line(line) for line in source.split("\n"))
