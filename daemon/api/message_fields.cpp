#include "daemon/api/message_fields.h"

namespace microvol::api {

void readField(const Message& message, const FieldDescriptor* field, int& value) {
    value = message.GetReflection()->GetInt32(message, field);
}

void readField(const Message& message, const FieldDescriptor* field, double& value) {
    value = message.GetReflection()->GetDouble(message, field);
}

void readField(const Message& message, const FieldDescriptor* field, bool& value) {
    value = message.GetReflection()->GetBool(message, field);
}

void readField(const Message& message, const FieldDescriptor* field, std::string& value) {
    value = message.GetReflection()->GetString(message, field);
}

void writeField(Message* message, const FieldDescriptor* field, int value) {
    message->GetReflection()->SetInt32(message, field, value);
}

void writeField(Message* message, const FieldDescriptor* field, double value) {
    message->GetReflection()->SetDouble(message, field, value);
}

void writeField(Message* message, const FieldDescriptor* field, bool value) {
    message->GetReflection()->SetBool(message, field, value);
}

void writeField(Message* message, const FieldDescriptor* field, const std::string& value) {
    message->GetReflection()->SetString(message, field, value);
}

}  // namespace microvol::api
