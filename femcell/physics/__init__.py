"""Physics on the bottom line: the lubrication film, the front and inlet closures, the gas
laws, and the singular solution at a pressure jump."""
