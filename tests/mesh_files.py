"""Writers of small COLLADA, ASCII FBX 7.4 and triangle-strip PLY files for
the mesh I/O tests: each stores a Mesh's positions, normals and UVs per face
corner, the way exporters do, under one node with a 4x4 transform."""

import numpy as np


def _floats(values):
    return " ".join(repr(float(x)) for x in np.asarray(values, dtype=np.float64).reshape(-1))


def write_dae(path, mesh, *, matrix=None, up_axis="Y_UP"):
    """COLLADA 1.4.1: one geometry with separately indexed positions,
    normals and UVs, instanced by a node whose <matrix> is ``matrix``
    (row-major 4x4, COLLADA's convention)."""
    matrix = np.eye(4) if matrix is None else np.asarray(matrix, dtype=np.float64)
    nv, nf = len(mesh.vertices), len(mesh.faces)
    # Three inputs with their own index each, all equal to the face's vertex.
    idx = np.repeat(mesh.faces.reshape(-1), 3)
    text = f"""<?xml version="1.0" encoding="utf-8"?>
<COLLADA xmlns="http://www.collada.org/2005/11/COLLADASchema" version="1.4.1">
  <asset><unit name="meter" meter="1"/><up_axis>{up_axis}</up_axis></asset>
  <library_geometries>
    <geometry id="g" name="g"><mesh>
      <source id="p"><float_array id="pa" count="{3 * nv}">{_floats(mesh.vertices)}</float_array>
        <technique_common><accessor source="#pa" count="{nv}" stride="3"><param name="X" type="float"/><param name="Y" type="float"/><param name="Z" type="float"/></accessor></technique_common></source>
      <source id="n"><float_array id="na" count="{3 * nv}">{_floats(mesh.normals)}</float_array>
        <technique_common><accessor source="#na" count="{nv}" stride="3"><param name="X" type="float"/><param name="Y" type="float"/><param name="Z" type="float"/></accessor></technique_common></source>
      <source id="t"><float_array id="ta" count="{2 * nv}">{_floats(mesh.uvs)}</float_array>
        <technique_common><accessor source="#ta" count="{nv}" stride="2"><param name="S" type="float"/><param name="T" type="float"/></accessor></technique_common></source>
      <vertices id="v"><input semantic="POSITION" source="#p"/></vertices>
      <triangles count="{nf}">
        <input semantic="VERTEX" source="#v" offset="0"/>
        <input semantic="NORMAL" source="#n" offset="1"/>
        <input semantic="TEXCOORD" source="#t" offset="2" set="0"/>
        <p>{" ".join(map(str, idx.tolist()))}</p>
      </triangles>
    </mesh></geometry>
  </library_geometries>
  <library_visual_scenes>
    <visual_scene id="s"><node id="obj" name="obj"><matrix>{_floats(matrix)}</matrix><instance_geometry url="#g"/></node></visual_scene>
  </library_visual_scenes>
  <scene><instance_visual_scene url="#s"/></scene>
</COLLADA>
"""
    with open(path, "w", encoding="utf-8") as fh:
        fh.write(text)


def write_fbx(path, mesh, *, translation=(0, 0, 0), rotation=(0, 0, 0), scale=(1, 1, 1)):
    """ASCII FBX 7.4: one Model (Lcl Translation/Rotation (degrees, XYZ
    order)/Scaling) with one Geometry; normals ByPolygonVertex Direct, UVs
    ByPolygonVertex IndexToDirect, as Blender and Maya write them."""
    corners = mesh.faces.reshape(-1)
    polygon = mesh.faces.copy()
    polygon[:, 2] = -polygon[:, 2] - 1  # a polygon's last index is stored as -(i+1)
    text = f"""; FBX 7.4.0 project file
FBXHeaderExtension:  {{
	FBXHeaderVersion: 1003
	FBXVersion: 7400
}}
GlobalSettings:  {{
	Version: 1000
	Properties70:  {{
		P: "UpAxis", "int", "Integer", "",1
		P: "UpAxisSign", "int", "Integer", "",1
		P: "FrontAxis", "int", "Integer", "",2
		P: "FrontAxisSign", "int", "Integer", "",1
		P: "CoordAxis", "int", "Integer", "",0
		P: "CoordAxisSign", "int", "Integer", "",1
		P: "UnitScaleFactor", "double", "Number", "",1
	}}
}}
Objects:  {{
	Geometry: 100, "Geometry::g", "Mesh" {{
		Vertices: *{3 * len(mesh.vertices)} {{
			a: {",".join(repr(float(x)) for x in mesh.vertices.reshape(-1))}
		}}
		PolygonVertexIndex: *{polygon.size} {{
			a: {",".join(map(str, polygon.reshape(-1).tolist()))}
		}}
		GeometryVersion: 124
		LayerElementNormal: 0 {{
			Version: 101
			Name: ""
			MappingInformationType: "ByPolygonVertex"
			ReferenceInformationType: "Direct"
			Normals: *{3 * len(corners)} {{
				a: {",".join(repr(float(x)) for x in mesh.normals[corners].reshape(-1))}
			}}
		}}
		LayerElementUV: 0 {{
			Version: 101
			Name: "map1"
			MappingInformationType: "ByPolygonVertex"
			ReferenceInformationType: "IndexToDirect"
			UV: *{2 * len(mesh.uvs)} {{
				a: {",".join(repr(float(x)) for x in mesh.uvs.reshape(-1))}
			}}
			UVIndex: *{len(corners)} {{
				a: {",".join(map(str, corners.tolist()))}
			}}
		}}
		Layer: 0 {{
			Version: 100
			LayerElement:  {{
				Type: "LayerElementNormal"
				TypedIndex: 0
			}}
			LayerElement:  {{
				Type: "LayerElementUV"
				TypedIndex: 0
			}}
		}}
	}}
	Model: 200, "Model::obj", "Mesh" {{
		Version: 232
		Properties70:  {{
			P: "Lcl Translation", "Lcl Translation", "", "A",{",".join(map(repr, map(float, translation)))}
			P: "Lcl Rotation", "Lcl Rotation", "", "A",{",".join(map(repr, map(float, rotation)))}
			P: "Lcl Scaling", "Lcl Scaling", "", "A",{",".join(map(repr, map(float, scale)))}
		}}
	}}
}}
Connections:  {{
	C: "OO",200,0
	C: "OO",100,200
}}
"""
    with open(path, "w", encoding="ascii") as fh:
        fh.write(text)


def write_ply_strips(path, vertices, strips, *, normals=None, uvs=None):
    """ASCII PLY whose faces are a ``tristrips`` element (one list property
    ``vertex_indices`` per strip, -1 restarting it), as VRML-era scanners and
    the Stanford tools write them."""
    props = (
        ["x", "y", "z"] + (["nx", "ny", "nz"] if normals is not None else []) + (["s", "t"] if uvs is not None else [])
    )
    columns = [np.asarray(vertices, dtype=np.float64)]
    columns += [np.asarray(c, dtype=np.float64) for c in (normals, uvs) if c is not None]
    rows = np.concatenate(columns, axis=1)
    lines = ["ply", "format ascii 1.0", f"element vertex {len(rows)}"]
    lines += [f"property float {p}" for p in props]
    lines += [f"element tristrips {len(strips)}", "property list int int vertex_indices", "end_header"]
    lines += [" ".join(repr(float(x)) for x in row) for row in rows.tolist()]
    lines += [" ".join(map(str, [len(s), *s])) for s in strips]
    with open(path, "w", encoding="ascii") as fh:
        fh.write("\n".join(lines) + "\n")
