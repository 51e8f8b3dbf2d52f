"""What a dispatch backend raises on purpose; the API maps each one to an HTTP status."""

from __future__ import annotations

from body.exceptions import GaitlabError

__all__ = ["ChildJobError", "DispatchError", "JobFailed", "JobTimeout", "QueueUnavailable"]


class DispatchError(GaitlabError):
    """Base class of the errors the backends raise on purpose."""


class JobFailed(DispatchError):
    """A job failed (its own error, or it vanished from the queue); the message says how."""


class JobTimeout(DispatchError):
    """A job did not finish within the time its caller gave it."""


class QueueUnavailable(DispatchError):
    """Redis does not answer, so no job can be sent or read."""


class ChildJobError(DispatchError):
    """A job's failure in a pool child, as its traceback text.

    Re-raised as plain text because the job's own exception may not survive pickling
    back to the parent (one whose __init__ takes keyword-only arguments does not), and
    an unpicklable result breaks the whole pool.
    """
