# SPDX-License-Identifier: GPL-2.0-or-later
"""The cases, one module per kind of :data:`~..registry.KINDS` (the module
is named after the kind); each registers its cases when imported."""
