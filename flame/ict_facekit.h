#pragma once

// ICT-FaceKit light model (Li et al., "Learning Formation of Physically-Based Face Attributes",
// CVPR 2020; MIT licence), as converted in ../shared/data/ict_facekit/ (its README.md): the face
// and head/neck part, 11248 vertices, 100 identity modes (deltas, already scaled by their standard
// deviation) and 53 ARKit-style expression blendshapes (deltas, activations in [0, 1]), in cm,
// x subject's left, y up, z out of the face. Loaded in mm (x10).
//
// Regions: "face" = fitting_vertices.npy restricted to the narrow face area [0, 6705] (the region
// that lps_fit.json was fitted on); "narrow_face" = [0, 6705]; "back_head" = [9409, 11247];
// "eyes" and "mouth" = vertices within 6 mm of the eye and mouth openings (boundary loops of 42
// and 74 edges); "neck" = vertices within 20 mm of the neck's boundary loop.
// The triangles are faces.npy (open eyes and mouth); mediapipe468 comes from
// mediapipe468_embedding.npz when present.

#include "flame/morphable_model.h"
#include "util/file.h"

namespace dpface {

// Throws InputError naming the file when one is missing or has the wrong shape.
MorphableModel LoadIctFaceKit(const fs::path& dir);

// The face part of ICT-FaceKit that dpface ships as its default model (`dpface model_builder
// --source ict`): the vertices within `radius_mm` of the mean's nose tip (MediaPipe landmark 1)
// that are in neither "back_head" nor "neck", as one connected piece (the nose tip's) — enough
// for the NoW-style crop (~95 mm about the nose) and what stereo sees — with the leading `num_identity` identity modes and every
// expression; named "ict_face". Throws InputError when `ict` has no MediaPipe embedding.
MorphableModel CutIctFace(const MorphableModel& ict, double radius_mm, int num_identity);

}  // namespace dpface
