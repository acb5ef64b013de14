"""The kernel form, now part of the controller contract (a re-export)."""

from ..control.contract import KernelForm as KernelForm
