"""The paper's Proposition 7 transcribed as data: for a kinetically unique metric and
a subset S of the coordinate inputs, the families of decoupling fields it states,
each a set of input indices whose span it calls decoupling (1-based, paper notation:
1-3 translations, 4-6 rotations; axis of input i is (i - 1) % 3).

Where the paper's index ranges are garbled (Case 5(2) writes "a in V - (k+3)" for an
axial pair ``h_a, h_{a+3}``), the reading that type-checks is used and noted."""

from __future__ import annotations

from itertools import combinations

U = (1, 2, 3)
V = (4, 5, 6)


def axis(i: int) -> int:
    return (i - 1) % 3


def paper_families(subset: tuple[int, ...]) -> list[frozenset[int]]:
    s = tuple(sorted(subset))
    m = len(s)
    translations = [i for i in s if i in U]
    rotations = [i for i in s if i in V]
    if m == 1:
        return [frozenset(s)]
    if m == 2:
        if axis(s[0]) == axis(s[1]):
            return [frozenset(s)]
        return [frozenset([s[0]]), frozenset([s[1]])]
    if m == 3:
        if s == (1, 2, 3):
            return [frozenset([i]) for i in U]
        if s == (4, 5, 6):
            return [frozenset(s)]
        axes = {axis(i) for i in s}
        if len(axes) == 3:
            return [frozenset(s)]  # "every vector field is decoupling"
        (a,) = [t for t in translations if t + 3 in rotations]
        (other,) = [i for i in s if i not in (a, a + 3)]
        return [frozenset([a, a + 3]), frozenset([other])]
    if m == 4:
        if len(translations) == 3:
            (k,) = rotations
            i, j = [t for t in U if t != k - 3]
            return [frozenset([k - 3, k]), frozenset([i, j, k])]
        if len(rotations) == 3:
            (i,) = translations
            return [frozenset([i, i + 3]), frozenset(V)]
        i, j = translations
        if {r - 3 for r in rotations} == {i, j}:  # two axes repeated
            return [frozenset([a]) for a in s] + [frozenset([i, i + 3]), frozenset([j, j + 3])]
        # one axis repeated: {i, j, i+3, k+3}
        (i,) = [t for t in translations if t + 3 in rotations]
        (j,) = [t for t in translations if t != i]
        (k3,) = [r for r in rotations if r != i + 3]
        return [frozenset([i, i + 3]), frozenset([i, j, k3])]
    if m == 5:
        if len(translations) == 3:
            (k,) = [r for r in V if r not in s]  # the missing rotation
            out = [frozenset([a, a + 3, k - 3]) for a in U if a != k - 3]
            out += [frozenset(U)]  # (b): h_a, h_b, h_{k-3} with a, b in U - (k-3)
            out += [frozenset([k - 3, b]) for b in U if b != k - 3]
            return out + [frozenset([k - 3])]
        (k,) = [t for t in U if t not in s]  # the missing translation
        out = [frozenset([a, a + 3, k + 3]) for a in U if a != k]  # read as a in U - k
        out += [frozenset(V)]  # (b): h_a, h_b, h_{k+3} with a, b in V - (k+3)
        out += [frozenset([k + 3, b]) for b in V if b != k + 3]
        return out + [frozenset([k + 3])]
    return [frozenset(s)]


def all_subsets() -> list[tuple[int, ...]]:
    return [c for k in range(1, 7) for c in combinations(range(1, 7), k)]
