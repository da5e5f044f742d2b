"""The human trainer's review page: a local web page served by the training process (``trainer=browser``)."""

from magaisil.judges.browser.judge import BrowserJudge
from magaisil.judges.browser.server import TOKEN_HEADER, ReviewServer, create_app

__all__ = ["TOKEN_HEADER", "BrowserJudge", "ReviewServer", "create_app"]
