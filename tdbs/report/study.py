"""Study pages (placeholder)."""


def study_kind(folder):
    return None


def study_page(folder, **options):
    raise NotImplementedError
