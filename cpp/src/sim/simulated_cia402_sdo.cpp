// SimulatedCia402Drive's SDO server: expedited and segmented upload and download, standard
// abort codes.
#include "servoloop/sim/simulated_cia402_drive.hpp"

#include <algorithm>
#include <cstddef>

namespace servoloop::sim {

namespace co = drivers::canopen;

// ---- SDO server ----------------------------------------------------------------------------------

void SimulatedCia402Drive::sdo_reply(const co::SdoMessage& m) noexcept {
  can::Frame f;
  f.id = co::kSdoResponseBase + params_.node_id;
  f.len = co::kSdoLength;
  co::encode_sdo(m, std::span<std::uint8_t, co::kSdoLength>(f.data.data(), co::kSdoLength));
  emit(f);
}

void SimulatedCia402Drive::sdo_abort(std::uint16_t index, std::uint8_t sub, std::uint32_t code) noexcept {
  transfer_.active = false;
  ++counters_.sdo_aborts;
  sdo_reply(co::sdo_abort(index, sub, code));
}

void SimulatedCia402Drive::sdo_initiate_upload(const co::SdoMessage& m) noexcept {
  transfer_.active = false;
  const Entry* e = find(m.index, m.subindex);
  if (!e) return sdo_abort(m.index, m.subindex, index_exists(m.index) ? co::kAbortNoSubindex : co::kAbortNoObject);
  co::SdoMessage r;
  r.kind = co::SdoKind::kInitiateUploadResponse;
  r.index = m.index;
  r.subindex = m.subindex;
  r.size_indicated = true;
  if (e->bits != 0) {
    r.expedited = true;
    r.data_len = static_cast<std::uint8_t>(e->bits / 8);
    for (std::size_t k = 0; k < r.data_len; ++k) r.data[k] = static_cast<std::uint8_t>(e->value >> (8 * k));
    return sdo_reply(r);
  }
  const auto text = string_value(m.index);
  if (text.size() <= co::kSdoExpeditedMax) {
    r.expedited = true;
    r.data_len = static_cast<std::uint8_t>(text.size());
    std::copy(text.begin(), text.end(), r.data.begin());
    return sdo_reply(r);
  }
  transfer_ = Transfer{};
  transfer_.active = true;
  transfer_.upload = true;
  transfer_.index = m.index;
  transfer_.subindex = m.subindex;
  transfer_.source = text;
  transfer_.size = text.size();
  r.size = static_cast<std::uint32_t>(transfer_.size);
  sdo_reply(r);
}

void SimulatedCia402Drive::sdo_upload_segment(const co::SdoMessage& m) noexcept {
  Transfer& t = transfer_;
  if (!t.active || !t.upload) return sdo_abort(t.index, t.subindex, co::kAbortCommandSpecifier);
  if (m.toggle != t.toggle) return sdo_abort(t.index, t.subindex, co::kAbortToggleBit);
  const std::size_t n = std::min(co::kSdoSegmentMax, t.size - t.offset);
  const bool last = t.offset + n == t.size;
  sdo_reply(co::sdo_segment(co::SdoKind::kUploadSegmentResponse, t.toggle, last,
                            std::span<const std::uint8_t>(reinterpret_cast<const std::uint8_t*>(t.source.data()) + t.offset, n)));
  t.offset += n;
  t.toggle = !t.toggle;
  if (last) t.active = false;
}

void SimulatedCia402Drive::sdo_initiate_download(const co::SdoMessage& m) noexcept {
  transfer_.active = false;
  Entry* e = find(m.index, m.subindex);
  if (!e) return sdo_abort(m.index, m.subindex, index_exists(m.index) ? co::kAbortNoSubindex : co::kAbortNoObject);
  if (e->access != Access::kRw) return sdo_abort(m.index, m.subindex, co::kAbortReadOnly);
  const std::size_t width = e->bits / 8U;
  const bool numeric = e->bits != 0;
  if (m.expedited) {
    if (numeric && m.size_indicated && m.data_len != width) return sdo_abort(m.index, m.subindex, co::kAbortTypeLength);
    if (numeric) {
      std::uint32_t v = 0;
      for (std::size_t k = 0; k < std::min<std::size_t>(m.data_len, 4); ++k) v |= std::uint32_t{m.data[k]} << (8 * k);
      if (const std::uint32_t code = write(*e, v)) return sdo_abort(m.index, m.subindex, code);
    } else if (!write_string(m.index, m.payload())) {
      return sdo_abort(m.index, m.subindex, co::kAbortTypeLength);
    }
  } else {
    const std::size_t size = m.size_indicated ? m.size : transfer_.buffer.size();
    if ((numeric && size != width) || size > transfer_.buffer.size()) {
      return sdo_abort(m.index, m.subindex, co::kAbortTypeLength);
    }
    transfer_ = Transfer{};
    transfer_.active = true;
    transfer_.index = m.index;
    transfer_.subindex = m.subindex;
    transfer_.size = size;
  }
  co::SdoMessage r;
  r.kind = co::SdoKind::kInitiateDownloadResponse;
  r.index = m.index;
  r.subindex = m.subindex;
  sdo_reply(r);
}

void SimulatedCia402Drive::sdo_download_segment(const co::SdoMessage& m) noexcept {
  Transfer& t = transfer_;
  if (!t.active || t.upload) return sdo_abort(t.index, t.subindex, co::kAbortCommandSpecifier);
  if (m.toggle != t.toggle) return sdo_abort(t.index, t.subindex, co::kAbortToggleBit);
  if (t.offset + m.data_len > t.size) return sdo_abort(t.index, t.subindex, co::kAbortTypeLength);
  std::copy_n(m.data.begin(), m.data_len, t.buffer.begin() + static_cast<std::ptrdiff_t>(t.offset));
  t.offset += m.data_len;
  if (m.last) {
    t.active = false;
    Entry* e = find(t.index, t.subindex);
    const std::span<const std::uint8_t> data(t.buffer.data(), t.offset);
    std::uint32_t code = 0;
    if (e == nullptr) {
      code = co::kAbortNoObject;
    } else if (e->bits == 0) {
      code = write_string(t.index, data) ? 0 : co::kAbortTypeLength;
    } else if (t.offset != e->bits / 8U) {
      code = co::kAbortTypeLength;
    } else {
      std::uint32_t v = 0;
      for (std::size_t k = 0; k < t.offset; ++k) v |= std::uint32_t{data[k]} << (8 * k);
      code = write(*e, v);
    }
    if (code != 0) return sdo_abort(t.index, t.subindex, code);
  }
  co::SdoMessage r;
  r.kind = co::SdoKind::kDownloadSegmentResponse;
  r.toggle = t.toggle;
  t.toggle = !t.toggle;
  sdo_reply(r);
}

void SimulatedCia402Drive::handle_sdo(const can::Frame& frame) noexcept {
  const auto m = co::decode_sdo_request(frame.payload());
  if (!m) {
    ++counters_.malformed;
    // A full-length frame with an unknown command specifier gets the standard abort.
    if (frame.len == co::kSdoLength) sdo_abort(0, 0, co::kAbortCommandSpecifier);
    return;
  }
  ++counters_.sdo_requests;
  switch (m->kind) {
    case co::SdoKind::kInitiateUpload: return sdo_initiate_upload(*m);
    case co::SdoKind::kUploadSegment: return sdo_upload_segment(*m);
    case co::SdoKind::kInitiateDownload: return sdo_initiate_download(*m);
    case co::SdoKind::kDownloadSegment: return sdo_download_segment(*m);
    case co::SdoKind::kAbort: transfer_.active = false; return;
    default: return sdo_abort(m->index, m->subindex, co::kAbortCommandSpecifier);
  }
}

}  // namespace servoloop::sim
