#pragma once

// Reading and writing one scalar field of a protobuf message by its descriptor, for the tables
// that name each parameter once and convert the API's messages by walking them
// (parameter_table.h). The C++ type picks the accessor; cppTypeOf says which
// protobuf type a C++ type is read as, so that a table's tests can hold it to the message.

#include <string>
#include <type_traits>

#include <google/protobuf/descriptor.h>
#include <google/protobuf/message.h>

namespace microvol::api {

using google::protobuf::FieldDescriptor;
using google::protobuf::Message;

void readField(const Message& message, const FieldDescriptor* field, int& value);
void readField(const Message& message, const FieldDescriptor* field, double& value);
void readField(const Message& message, const FieldDescriptor* field, bool& value);
void readField(const Message& message, const FieldDescriptor* field, std::string& value);

void writeField(Message* message, const FieldDescriptor* field, int value);
void writeField(Message* message, const FieldDescriptor* field, double value);
void writeField(Message* message, const FieldDescriptor* field, bool value);
void writeField(Message* message, const FieldDescriptor* field, const std::string& value);

template <typename T>
constexpr FieldDescriptor::CppType cppTypeOf() {
    if constexpr (std::is_same_v<T, int>) {
        return FieldDescriptor::CPPTYPE_INT32;
    } else if constexpr (std::is_same_v<T, double>) {
        return FieldDescriptor::CPPTYPE_DOUBLE;
    } else if constexpr (std::is_same_v<T, bool>) {
        return FieldDescriptor::CPPTYPE_BOOL;
    } else {
        static_assert(std::is_same_v<T, std::string>, "a parameter is int, double, bool or text");
        return FieldDescriptor::CPPTYPE_STRING;
    }
}

}  // namespace microvol::api
