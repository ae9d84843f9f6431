"""Errors a user can fix (bad config, bad data file): printed as one clear line, no traceback."""


class UserError(Exception):
    pass
