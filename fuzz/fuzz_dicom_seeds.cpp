// Seeds for fuzz_dicom_rt: a small RT Structure Set (an EXTERNAL ROI of two planes with a hole,
// an organ, a point contour) and a small RT Plan (two beams, one isocentre, HFS), written with
// DCMTK in the explicit little-endian transfer syntax. The real files (1.9 MB / 0.3 MB) are
// beyond the fuzzer's input size; these keep every branch of the readers reachable.
#include <dcmtk/config/osconfig.h>
#include <dcmtk/dcmdata/dctk.h>

#include <cstdio>
#include <string>

namespace {

void put(DcmItem* it, const DcmTagKey& k, const char* v) {
  if (it->putAndInsertString(k, v).bad()) std::abort();
}

DcmItem* add(DcmItem* parent, const DcmTagKey& seq) {
  DcmItem* it = nullptr;
  if (parent->findOrCreateSequenceItem(seq, it, -2).bad() || !it) std::abort();
  return it;
}

void save(DcmFileFormat& ff, const std::string& path) {
  if (ff.saveFile(path.c_str(), EXS_LittleEndianExplicit).bad()) {
    std::fprintf(stderr, "cannot write %s\n", path.c_str());
    std::exit(1);
  }
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: fuzz_dicom_seeds DIR\n");
    return 2;
  }
  const std::string dir = argv[1];
  {
    DcmFileFormat ff;
    DcmDataset* ds = ff.getDataset();
    put(ds, DCM_SOPClassUID, UID_RTStructureSetStorage);
    put(ds, DCM_Modality, "RTSTRUCT");
    put(ds, DCM_StructureSetLabel, "fuzz");
    const char* names[2] = {"BODY", "Heart"};
    for (int r = 0; r < 2; ++r) {
      DcmItem* roi = add(ds, DCM_StructureSetROISequence);
      put(roi, DCM_ROINumber, r == 0 ? "1" : "2");
      put(roi, DCM_ROIName, names[r]);
      DcmItem* obs = add(ds, DCM_RTROIObservationsSequence);
      put(obs, DCM_ReferencedROINumber, r == 0 ? "1" : "2");
      put(obs, DCM_RTROIInterpretedType, r == 0 ? "EXTERNAL" : "ORGAN");
      DcmItem* rc = add(ds, DCM_ROIContourSequence);
      put(rc, DCM_ReferencedROINumber, r == 0 ? "1" : "2");
      for (int z = 0; z < 2; ++z) {
        const double s = r == 0 ? 100 : 20, zz = -3.0 + 3 * z;
        char buf[256];
        std::snprintf(buf, sizeof buf, "%g\\%g\\%g\\%g\\%g\\%g\\%g\\%g\\%g\\%g\\%g\\%g", -s, -s, zz, s, -s, zz, s, s,
                      zz, -s, s, zz);
        DcmItem* c = add(rc, DCM_ContourSequence);
        put(c, DCM_ContourGeometricType, "CLOSED_PLANAR");
        put(c, DCM_NumberOfContourPoints, "4");
        put(c, DCM_ContourData, buf);
        if (r == 0 && z == 1) {  // a hole
          DcmItem* h = add(rc, DCM_ContourSequence);
          put(h, DCM_ContourGeometricType, "CLOSED_PLANAR");
          put(h, DCM_NumberOfContourPoints, "3");
          put(h, DCM_ContourData, "-10\\-10\\0\\10\\-10\\0\\0\\10\\0");
        }
      }
      if (r == 1) {
        DcmItem* p = add(rc, DCM_ContourSequence);
        put(p, DCM_ContourGeometricType, "POINT");
        put(p, DCM_NumberOfContourPoints, "1");
        put(p, DCM_ContourData, "1\\2\\3");
      }
    }
    save(ff, dir + "/rtss_small.dcm");
  }
  {
    DcmFileFormat ff;
    DcmDataset* ds = ff.getDataset();
    put(ds, DCM_SOPClassUID, UID_RTPlanStorage);
    put(ds, DCM_Modality, "RTPLAN");
    put(ds, DCM_RTPlanLabel, "fuzz");
    DcmItem* ps = add(ds, DCM_PatientSetupSequence);
    put(ps, DCM_PatientSetupNumber, "1");
    put(ps, DCM_PatientPosition, "HFS");
    for (int b = 0; b < 2; ++b) {
      DcmItem* beam = add(ds, DCM_BeamSequence);
      put(beam, DCM_BeamNumber, b == 0 ? "1" : "2");
      put(beam, DCM_BeamName, b == 0 ? "RAO" : "LPO");
      put(beam, DCM_TreatmentDeliveryType, "TREATMENT");
      put(beam, DCM_ReferencedPatientSetupNumber, "1");
      DcmItem* cp = add(beam, DCM_ControlPointSequence);
      put(cp, DCM_IsocenterPosition, "12.5\\-40.25\\101");
    }
    save(ff, dir + "/rtplan_small.dcm");
  }
  return 0;
}
