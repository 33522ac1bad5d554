float32[] float32_data
int32[] int32_data
int16[] int16_data
int8[] int8_data 
uint8[] uint8_data

