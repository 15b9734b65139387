"""The compiled core ``ffadapt._core`` where it is built, imported once for every stage.

``_core`` is the module, or None where it is not built (``FFADAPT_BUILD_CORE=0``) or does not
import; :data:`IMPORT_ERROR` then says why, :data:`BUILD_HINT` how to get it.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

#: how to get the compiled core, for the error where it is missing
BUILD_HINT = (
    "the compiled core ffadapt._core is not built (install with a C++17 compiler: "
    "pip install -e . from the checkout, without FFADAPT_BUILD_CORE=0)"
)

#: why ``ffadapt._core`` did not import ("" if it did)
IMPORT_ERROR = ""
if TYPE_CHECKING:  # the build's stub, ffadapt/_core.pyi: the core's real signatures
    from . import _core
else:
    try:  # built by pip install unless FFADAPT_BUILD_CORE=0
        from . import _core
    except ImportError as e:  # pragma: no cover - depends on the install
        _core = None
        IMPORT_ERROR = str(e).splitlines()[0] if str(e) else type(e).__name__
