"""Reading task files and sweep specs: YAML with line numbers, JSON Schemas, file/line/key errors."""
