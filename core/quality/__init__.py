"""Quality of a quad mesh: the report against its input triangles, and the layout score against an expert quad mesh."""
