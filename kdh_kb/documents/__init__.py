"""The JSON documents every command emits (the shared contract) and the builders of each command's document."""
