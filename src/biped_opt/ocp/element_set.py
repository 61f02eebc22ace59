"""The element derivatives of one NLP structure, in casadi's virtual machine or compiled."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

from biped_opt.ocp import codegen
from biped_opt.ocp.structured import NlpFunctions, element_derivatives, nlp_functions

__all__ = ["ElementSet"]


class ElementSet:
    """Derivative functions of the elements of an NLP (generated once per structure) and the
    NLP functions assembled from them.

    Attributes:
        generate_s: time spent generating the element derivatives [s].
    """

    def __init__(self, nlp: Any) -> None:
        t0 = time.perf_counter()
        self._nlp_sizes = (nlp.n_w, int(nlp.c.numel()), nlp.n_g)
        self._order = nlp.element_order
        self.derivatives = [element_derivatives(e, f"el{i}") for i, e in enumerate(nlp.elements)]
        self.generate_s = time.perf_counter() - t0
        self._requested = False
        self._vm: NlpFunctions | None = None
        self._compiled: NlpFunctions | None = None

    def all_functions(self) -> list:
        """Every element function, in a fixed order (what the compiled library holds)."""
        return [fn for d in self.derivatives for fn in d.functions()]

    def refresh(self, mode: str, folder: Path | None = None, compiler: str | None = None) -> bool:
        """Look for (``mode`` "background": request once; "wait": build now) the compiled
        library in ``folder`` (default :func:`~biped_opt.ocp.codegen.compiled_cache_dir`)
        built with ``compiler`` (a name or path; None: ``cc``, else ``gcc``; ``""``: none);
        True when it was newly found (solvers made before should be remade)."""
        if self._compiled is not None or mode == "off":
            return False
        cc = codegen.find_compiler(compiler) if compiler != "" else None
        if cc is None:
            found = None
        elif mode == "wait" or not self._requested:
            found = codegen.request_library(self.all_functions(), mode == "wait", folder, cc)
            self._requested = True
        else:
            found = codegen.load_library(self.all_functions(), folder, cc)
        if found is None:
            return False
        n_w, n_c, n_g = self._nlp_sizes
        self._compiled = nlp_functions(self.derivatives, self._order, n_w, n_c, n_g, found)
        return True

    def compiled(self, mode: str) -> bool:
        """Whether :meth:`functions` with ``mode`` gives the compiled library."""
        return mode != "off" and self._compiled is not None

    def functions(self, mode: str) -> NlpFunctions:
        """The NLP functions: compiled when :meth:`compiled`, else the virtual machine's."""
        if self.compiled(mode):
            return self._compiled
        if self._vm is None:
            n_w, n_c, n_g = self._nlp_sizes
            self._vm = nlp_functions(self.derivatives, self._order, n_w, n_c, n_g)
        return self._vm
