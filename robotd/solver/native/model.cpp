// The model reaches C++ exactly: Pinocchio's own serialization of the Python pin.Model.
#include <pinocchio/serialization.hpp>

#include "model_impl.hpp"

namespace robotd {

Model::Model(const std::string& text) : impl_(std::make_unique<Impl>()) {
  impl_->model.loadFromString(text);
}

}  // namespace robotd
