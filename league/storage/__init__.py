"""League state in a relational database: SQLAlchemy models, Alembic migrations, repository.

`open_database(url)` migrates the database to the latest revision and returns a session
factory; `repository` holds the keyword-only functions that read and write rows.
"""

from .db import open_database

__all__ = ["open_database"]
