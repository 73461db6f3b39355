"""The paper's experimental protocol over a zoo of controllers (`clearance study`)."""
